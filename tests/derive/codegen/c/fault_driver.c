/* Test driver (hand-written, not generated): fault injection and a nominal closed loop on
 * omip_control_step, meant to run under -fsanitize=address,undefined,float-divide-by-zero.
 * Exit code 0 when every case gives a fault code (or OK) and a finite command. */
#include <float.h>
#include <stdio.h>
#include "omip_internal.h"

static int finite_cmd(const omip_command *c)
{
    int i, ok = isfinite(c->F_x) && isfinite(c->F_y) && isfinite(c->N_z)
                && isfinite(c->lhat_x) && isfinite(c->lhat_y);
    for (i = 0; i < OMIP_N_WHEELS; ++i) {
        ok = ok && isfinite(c->F_w[i]);
    }
    return ok;
}

int main(void)
{
    const omip_params p = OMIP_ROBOT_DEFAULTS;
    const omip_reference r = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, 0.0};
    const omip_real half_pi = OMIP_R(1.57079632679489661923);
    omip_real bad[10];
    int i, field, failures = 0;
    omip_state s;
    omip_command c;

    bad[0] = half_pi;
    bad[1] = -half_pi;
    bad[2] = nextafter(half_pi, 4.0);
    bad[3] = nextafter(half_pi, 0.0);
    bad[4] = (omip_real)(float)half_pi;
    bad[5] = NAN;
    bad[6] = INFINITY;
    bad[7] = -INFINITY;
    bad[8] = OMIP_R(1e300);
    bad[9] = OMIP_R(-1e300);
    for (field = 0; field < 8; ++field) {
        for (i = 0; i < 10; ++i) {
            omip_real *slot;
            int status;
            s.alpha = 0.1;
            s.alphadot = 0.0;
            s.beta = -0.1;
            s.betadot = 0.0;
            s.lhat_x = 0.3;
            s.lhat_y = 0.3;
            s.psi = 0.0;
            s.psidot = 0.0;
            slot = &s.alpha + field;
            *slot = bad[i];
            status = omip_control_step(&p, &s, &r, 0.01, &c);
            if (!finite_cmd(&c)) {
                printf("field %d case %d: non-finite command (status %d)\n", field, i, status);
                ++failures;
            }
            /* angles past the limit, NaN, Inf must fault; 1e300 rates must fault too; a
             * NaN or Inf heading must fault */
            if ((((field == 0 || field == 2 || i >= 5) && field < 4)
                 || (field >= 6 && i >= 5 && i <= 7)) && status == OMIP_OK) {
                printf("field %d case %d: no fault\n", field, i);
                ++failures;
            }
        }
    }
    /* nominal: a short closed loop on the generated planar model (RK4 on one plane) */
    {
        omip_real q[2] = {0.0, 0.2}, dq[2] = {0.0, 0.0}, ddq[2], pm[4] = {0.5, 0.1, 0.3, 9.81};
        const omip_real h = OMIP_R(0.001);
        int k;
        s.alpha = 0.2;
        s.alphadot = 0.0;
        s.beta = 0.1;
        s.betadot = 0.0;
        s.lhat_x = 0.5;
        s.lhat_y = 0.5;
        s.psi = 0.0;
        s.psidot = 0.0;
        for (k = 0; k < 5000; ++k) {
            int status;
            s.alpha = q[1];
            s.alphadot = dq[1];
            status = omip_control_step(&p, &s, &r, h, &c);
            if (status & ~OMIP_FAULT_SATURATED) {
                printf("nominal step %d: status %d\n", k, status);
                return 1;
            }
            s.lhat_x = c.lhat_x;
            omip_planar_dynamics(q, dq, c.F_x, pm, ddq); /* explicit Euler is enough here */
            q[0] += h * dq[0];
            q[1] += h * dq[1];
            dq[0] += h * ddq[0];
            dq[1] += h * ddq[1];
        }
        if (!(OMIP_FABS(q[1]) < 1e-3)) {
            printf("nominal: alpha did not converge (%g)\n", (double)q[1]);
            return 1;
        }
    }
    return failures ? 1 : 0;
}
