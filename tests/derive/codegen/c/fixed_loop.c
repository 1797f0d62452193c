/* The paper's scenario in closed loop twice: the double-precision omip_period and the
 * fixed-point omip_q_period (its inputs quantized to their formats), each every 10 ms and
 * held, on the coupled plant (omip_dynamics, RK4 at 1 ms), 20 s from the Table 2 start.
 * Prints the largest differences between the two runs and each run's final state:
 *   fixed_loop: dalpha dbeta dlhat dF final_alpha_d final_beta_d final_alpha_q final_beta_q
 *               lhat_x_d lhat_x_q status_d status_q
 * Test tooling (tests/derive/codegen/test_fixed_point.py), not generated. */
#include <math.h>
#include <stdio.h>
#include "omip.h"
#include "omip_fixed.h"
#include "omip_model.h"

#define N_STATE 10
#define SUB 10 /* RK4 steps of 1 ms per control period */

static const double PLANT_P[7] = {0.5, 0.1, 0.3, 9.81, 0.0, 0.0, 0.0}; /* M, m, l, g, I, c, k */
static const double L = 0.2, I_Z = 0.01;

static void rhs(const double z[N_STATE], const double Fw[OMIP_N_WHEELS], double dz[N_STATE])
{
    double wrench[3], F[2];
    int i;
    for (i = 0; i < 4; ++i) {
        dz[i] = z[4 + i];
    }
    omip_platform_force(Fw, L, wrench);
    omip_platform_motion(wrench, z[8], I_Z, F, &dz[9]);
    dz[8] = z[9];
    omip_dynamics(z, z + 4, F, PLANT_P, dz + 4);
}

static void rk4(double z[N_STATE], const double Fw[OMIP_N_WHEELS], double h)
{
    double k1[N_STATE], k2[N_STATE], k3[N_STATE], k4[N_STATE], t[N_STATE];
    int i;
    rhs(z, Fw, k1);
    for (i = 0; i < N_STATE; ++i) t[i] = z[i] + h / 2 * k1[i];
    rhs(t, Fw, k2);
    for (i = 0; i < N_STATE; ++i) t[i] = z[i] + h / 2 * k2[i];
    rhs(t, Fw, k3);
    for (i = 0; i < N_STATE; ++i) t[i] = z[i] + h * k3[i];
    rhs(t, Fw, k4);
    for (i = 0; i < N_STATE; ++i) z[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
}

/* the paper's robot: three wheels */
static const int FW_FRAC[OMIP_Q_N_WHEELS] = {OMIP_Q_FRAC_OUT_F_W_0, OMIP_Q_FRAC_OUT_F_W_1,
                                             OMIP_Q_FRAC_OUT_F_W_2};

static int32_t q(double x, int f)
{
    return (int32_t)lround(x * ldexp(1.0, f));
}

int main(void)
{
    const omip_params params = OMIP_ROBOT_DEFAULTS;
    omip_controller ctl;
    const double h = 0.001, dt = SUB * h;
    double zd[N_STATE] = {0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double zq[N_STATE] = {0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double ld[2] = {0.5, 0.5}, Fd[OMIP_N_WHEELS], Fq[OMIP_N_WHEELS];
    int32_t lq[2];
    double dalpha = 0, dbeta = 0, dlhat = 0, dF = 0;
    int status_d = 0, status_q = 0, k, j, w;
    lq[0] = lq[1] = q(0.5, OMIP_Q_FRAC_LHAT_X);
    if (omip_init(&params, &ctl) != OMIP_OK) {
        return 1;
    }
    for (k = 0; k < 2000; ++k) {
        omip_state s = {0};
        omip_reference ref = {{0, 0, 0}, {0, 0, 0}, 0};
        omip_command c;
        omip_q_state qs;
        omip_q_reference qr = {{0, 0, 0}, {0, 0, 0}, 0};
        omip_q_command qc;
        double v[2], duty[OMIP_N_WHEELS];
        int32_t qv[2], qduty[OMIP_Q_N_WHEELS];
        s.alpha = zd[2]; s.beta = zd[3]; s.alphadot = zd[6]; s.betadot = zd[7];
        s.psi = zd[8]; s.psidot = zd[9]; s.lhat_x = ld[0]; s.lhat_y = ld[1];
        v[0] = zd[4]; v[1] = zd[5];
        status_d |= omip_period(&ctl, &s, &ref, v, dt, &c, duty);
        ld[0] = c.lhat_x; ld[1] = c.lhat_y;
        for (w = 0; w < OMIP_N_WHEELS; ++w) Fd[w] = c.F_w[w];
        qs.alpha = q(zq[2], OMIP_Q_FRAC_ALPHA); qs.beta = q(zq[3], OMIP_Q_FRAC_BETA);
        qs.alphadot = q(zq[6], OMIP_Q_FRAC_ALPHADOT); qs.betadot = q(zq[7], OMIP_Q_FRAC_BETADOT);
        qs.psi = q(zq[8], OMIP_Q_FRAC_PSI); qs.psidot = q(zq[9], OMIP_Q_FRAC_PSIDOT);
        qs.lhat_x = lq[0]; qs.lhat_y = lq[1];
        qv[0] = q(zq[4], OMIP_Q_FRAC_VELOCITY_0); qv[1] = q(zq[5], OMIP_Q_FRAC_VELOCITY_1);
        status_q |= omip_q_period(&qs, &qr, qv, q(dt, OMIP_Q_FRAC_DT), &qc, qduty);
        lq[0] = qc.lhat_x; lq[1] = qc.lhat_y;
        for (w = 0; w < OMIP_N_WHEELS; ++w) {
            Fq[w] = ldexp((double)qc.F_w[w], -FW_FRAC[w]);
            dF = fmax(dF, fabs(Fq[w] - Fd[w]));
        }
        for (j = 0; j < SUB; ++j) {
            rk4(zd, Fd, h);
            rk4(zq, Fq, h);
        }
        dalpha = fmax(dalpha, fabs(zq[2] - zd[2]));
        dbeta = fmax(dbeta, fabs(zq[3] - zd[3]));
        dlhat = fmax(dlhat, fabs(ldexp((double)lq[0], -OMIP_Q_FRAC_OUT_LHAT_X) - ld[0]));
    }
    printf("fixed_loop: %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %.9g %d %d\n", dalpha,
           dbeta, dlhat, dF, zd[2], zd[3], zq[2], zq[3], ld[0],
           ldexp((double)lq[0], -OMIP_Q_FRAC_OUT_LHAT_X), status_d, status_q);
    return 0;
}
