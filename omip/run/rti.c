/* omip compiled NMPC (omip/run/rti.py): the real-time iteration of omip/model/nmpc.py in C.
 *
 * Appended to CasADi's C of two functions, their C names given as macros:
 *   OMIP_STEP  (w, P, H, noise, F) -> (w+, y, meas)  one control period of the robot
 *   OMIP_YAW   ((psi, psidot), psi_ref, gains) -> N_z the heading law
 * and to omip_stage_lanes (z, p, psi, N_z, L, h) -> (rows, J), one shooting interval
 * (omip.model.nmpc.stage_function) for OMIP_LANES intervals at a time, lane-minor
 * (omip.run.simd); with the sizes OMIP_NX (8 states), OMIP_NU (2 forces), OMIP_NG (wheels),
 * OMIP_NP (model parameters), OMIP_NW, OMIP_NY, OMIP_NM (the loop's state, signal rows,
 * measurements) and OMIP_SZ_W, OMIP_SZ_IW, OMIP_SZ_ARG, OMIP_SZ_RES (CasADi's work sizes).
 *
 * One sample (omip_rti_sample): shift the guess by one interval, linearize every interval at it
 * (omip_stage_lanes), solve the QP in the step dw (its unconstrained minimizer when that meets
 * every bound, omip_rti_riccati; else HPIPM's OCP interface), add the step. Stage k of
 * the QP has x = ds_k, u = du_k; the dynamics are the gap's Jacobian blocks and the gap itself;
 * the cost is the stage cost's own Hessian and gradient at the guess; the wheel rows are D_k du_k
 * within the force bound; the first state is fixed at the measurement; the angles are boxed on
 * nodes 1..N. It is the problem the Python path (omip.model.nmpc.Nmpc) hands to the same solver
 * through casadi.conic, without the +-1e3 boxes that interface needs on the free variables.
 *
 * Every function returns a status: 0 success; OMIP_RTI_QP the QP was not solved (HPIPM's
 * status in *qp_status); OMIP_RTI_STATE the state was not finite; OMIP_RTI_EVAL a CasADi
 * function failed; OMIP_RTI_MEMORY out of memory or a bad size.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <hpipm_common.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_sol.h>
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_part_cond.h>

#define OMIP_WIDTH (OMIP_NX + OMIP_NU)
#define OMIP_ROWS (OMIP_NX + OMIP_NG)
#define OMIP_COLS (OMIP_WIDTH + OMIP_NX)
/* a stage's QP data: A, B, b, D, lg, ug, r, K, f */
#define OMIP_STAGE (OMIP_NX * OMIP_NX + OMIP_NX * OMIP_NU + OMIP_NX + OMIP_NG * OMIP_NU \
                    + 2 * OMIP_NG + OMIP_NU + OMIP_NU * OMIP_NX + OMIP_NU)
#define OMIP_MAX_N 200
#define OMIP_RTI_QP 1
#define OMIP_RTI_STATE 2
#define OMIP_RTI_EVAL 3
#define OMIP_RTI_MEMORY 4

typedef struct {
    int N, warm_up, has_guess, ia, ib, qp_status, qp_iter;
    int shortcut;               /* try the unconstrained minimizer first (omip_rti_riccati) */
    int unconstrained;          /* the last QP's answer was that minimizer */
    double t_lin, t_qp;         /* the last sample's time in the linearization and in HPIPM [s] */
    double ts, bound, fmax, L;
    double p[OMIP_NP], q[OMIP_NX], r[OMIP_NU], P[OMIP_NX * OMIP_NX];
    double *w, *dw, *rows, *J;  /* the guess, the step, each interval's rows and Jacobian */
    /* the QP's stage data (column-major), as handed to HPIPM, and the Riccati gains */
    double *A, *B, *b, *D, *lg, *ug, *lbx, *ubx, *gq, *gr, *K, *f;
    int N2;                     /* the blocks of the partially condensed QP (N: none) */
    void *block[10];            /* HPIPM's memory */
    struct d_ocp_qp_dim dim, dim2;
    struct d_ocp_qp qp, qp2;
    struct d_ocp_qp_sol sol, sol2;
    struct d_part_cond_qp_arg carg;
    struct d_part_cond_qp_ws cws;
    struct d_ocp_qp_ipm_arg arg;
    struct d_ocp_qp_ipm_ws ws;
    casadi_real work[OMIP_SZ_W + 1];
    casadi_int iw[OMIP_SZ_IW + 1];
    /* the intervals' linearization, OMIP_LANES at a time, lane-minor */
    double zin[OMIP_COLS * OMIP_LANES], pin[OMIP_NP * OMIP_LANES], psin[OMIP_LANES];
    double nzin[OMIP_LANES], Lin[OMIP_LANES], hin[OMIP_LANES], rout[OMIP_ROWS * OMIP_LANES];
    double jout[OMIP_ROWS * OMIP_COLS * OMIP_LANES];
} omip_rti;

/* Finiteness from the representation: no compiler flag (-ffast-math, -ffinite-math-only) can
 * fold it away, as it can isfinite() or x - x == 0. */
static int omip_rti_finite(double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    return (bits & UINT64_C(0x7ff0000000000000)) != UINT64_C(0x7ff0000000000000);
}

static void *omip_block(hpipm_size_t size)
{
    size_t n = ((size_t)size + 63) / 64 * 64 + 64;
    return aligned_alloc(64, n);
}

CASADI_SYMBOL_EXPORT void omip_rti_free(omip_rti *c)
{
    int k;
    if (!c) return;
    for (k = 0; k < 10; ++k) free(c->block[k]);
    free(c->w);
    free(c);
}

/* A context for horizon N (NULL when out of memory or N is out of range). q, r: the stage
 * weights' diagonals, already times ts; P: the terminal cost, column-major; ia, ib: where
 * alpha and beta sit in the state. */
CASADI_SYMBOL_EXPORT omip_rti *omip_rti_new(int N, double ts, const double *p, double L,
                                            double fmax, double bound, const double *q,
                                            const double *r, const double *P, int warm_up,
                                            int iter_max, int ia, int ib, int N2)
{
    int nx[OMIP_MAX_N + 1], nu[OMIP_MAX_N + 1], nbx[OMIP_MAX_N + 1], nbu[OMIP_MAX_N + 1];
    int ng[OMIP_MAX_N + 1], ns[OMIP_MAX_N + 1], idx0[OMIP_NX], idxa[2], k;
    int blocks[OMIP_MAX_N + 1];
    struct d_ocp_qp_dim *solved;
    double zeros[OMIP_NG * OMIP_NX];
    size_t size = (size_t)OMIP_WIDTH * N + OMIP_NX;
    omip_rti *c;
    if (N < 1 || N > OMIP_MAX_N || warm_up < 1 || iter_max < 1 || N2 < 1 || N2 > N) return NULL;
    c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->N = N; c->ts = ts; c->L = L; c->fmax = fmax; c->bound = bound;
    c->warm_up = warm_up; c->ia = ia; c->ib = ib; c->N2 = N2; c->shortcut = 1;
    memcpy(c->p, p, sizeof c->p);
    memcpy(c->q, q, sizeof c->q);
    memcpy(c->r, r, sizeof c->r);
    memcpy(c->P, P, sizeof c->P);
    for (k = 0; k < OMIP_LANES; ++k) {
        int i;
        for (i = 0; i < OMIP_NP; ++i) c->pin[i * OMIP_LANES + k] = p[i];
        c->Lin[k] = L;
        c->hin[k] = ts;
    }
    c->w = malloc(sizeof(double) * (2 * size + (size_t)N * (OMIP_ROWS + OMIP_ROWS * OMIP_COLS)
                                    + (size_t)N * OMIP_STAGE + (size_t)(N + 1) * (OMIP_NX + 4)));
    if (!c->w) { omip_rti_free(c); return NULL; }
    c->dw = c->w + size;
    c->rows = c->dw + size;
    c->J = c->rows + (size_t)N * OMIP_ROWS;
    c->A = c->J + (size_t)N * OMIP_ROWS * OMIP_COLS;
    c->B = c->A + (size_t)N * OMIP_NX * OMIP_NX;
    c->b = c->B + (size_t)N * OMIP_NX * OMIP_NU;
    c->D = c->b + (size_t)N * OMIP_NX;
    c->lg = c->D + (size_t)N * OMIP_NG * OMIP_NU;
    c->ug = c->lg + (size_t)N * OMIP_NG;
    c->gr = c->ug + (size_t)N * OMIP_NG;
    c->K = c->gr + (size_t)N * OMIP_NU;
    c->f = c->K + (size_t)N * OMIP_NU * OMIP_NX;
    c->gq = c->f + (size_t)N * OMIP_NU;
    c->lbx = c->gq + (size_t)(N + 1) * OMIP_NX;
    c->ubx = c->lbx + (size_t)(N + 1) * 2;
    for (k = 0; k <= N; ++k) {
        nx[k] = OMIP_NX;
        nu[k] = k < N ? OMIP_NU : 0;
        nbx[k] = k == 0 ? OMIP_NX : 2;
        nbu[k] = 0;
        ng[k] = k < N ? OMIP_NG : 0;
        ns[k] = 0;
    }
    if (!(c->block[0] = omip_block(d_ocp_qp_dim_memsize(N)))) { omip_rti_free(c); return NULL; }
    d_ocp_qp_dim_create(N, &c->dim, c->block[0]);
    d_ocp_qp_dim_set_all(nx, nu, nbx, nbu, ng, ns, &c->dim);
    if (!(c->block[1] = omip_block(d_ocp_qp_memsize(&c->dim)))
        || !(c->block[2] = omip_block(d_ocp_qp_sol_memsize(&c->dim)))
        || !(c->block[3] = omip_block(d_ocp_qp_ipm_arg_memsize(&c->dim)))) {
        omip_rti_free(c);
        return NULL;
    }
    d_ocp_qp_create(&c->dim, &c->qp, c->block[1]);
    d_ocp_qp_sol_create(&c->dim, &c->sol, c->block[2]);
    solved = &c->dim;
    if (N2 < N) {  /* HPIPM solves the partially condensed QP of N2 stages */
        d_part_cond_qp_compute_block_size(N, N2, blocks);
        if (!(c->block[5] = omip_block(d_ocp_qp_dim_memsize(N2)))) { omip_rti_free(c); return NULL; }
        d_ocp_qp_dim_create(N2, &c->dim2, c->block[5]);
        d_part_cond_qp_compute_dim(&c->dim, blocks, &c->dim2);
        if (!(c->block[6] = omip_block(d_ocp_qp_memsize(&c->dim2)))
            || !(c->block[7] = omip_block(d_ocp_qp_sol_memsize(&c->dim2)))
            || !(c->block[8] = omip_block(d_part_cond_qp_arg_memsize(N2)))) {
            omip_rti_free(c);
            return NULL;
        }
        d_ocp_qp_create(&c->dim2, &c->qp2, c->block[6]);
        d_ocp_qp_sol_create(&c->dim2, &c->sol2, c->block[7]);
        d_part_cond_qp_arg_create(N2, &c->carg, c->block[8]);
        d_part_cond_qp_arg_set_default(&c->carg);
        if (!(c->block[9] = omip_block(d_part_cond_qp_ws_memsize(&c->dim, blocks, &c->dim2,
                                                                  &c->carg)))) {
            omip_rti_free(c);
            return NULL;
        }
        d_part_cond_qp_ws_create(&c->dim, blocks, &c->dim2, &c->carg, &c->cws, c->block[9]);
        solved = &c->dim2;
    }
    if (!(c->block[3] = omip_block(d_ocp_qp_ipm_arg_memsize(solved)))) {
        omip_rti_free(c);
        return NULL;
    }
    d_ocp_qp_ipm_arg_create(solved, &c->arg, c->block[3]);
    d_ocp_qp_ipm_arg_set_default(SPEED, &c->arg);
    d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &c->arg);
    if (!(c->block[4] = omip_block(d_ocp_qp_ipm_ws_memsize(solved, &c->arg)))) {
        omip_rti_free(c);
        return NULL;
    }
    d_ocp_qp_ipm_ws_create(solved, &c->arg, &c->ws, c->block[4]);
    for (k = 0; k < OMIP_NX; ++k) idx0[k] = k;
    idxa[0] = ia;
    idxa[1] = ib;
    memset(zeros, 0, sizeof zeros);
    d_ocp_qp_set_idxbx(0, idx0, &c->qp);
    for (k = 1; k <= N; ++k) d_ocp_qp_set_idxbx(k, idxa, &c->qp);
    for (k = 0; k < N; ++k) {  /* the constant parts: the weights, C = 0 (forces on u only) */
        double Q[OMIP_NX * OMIP_NX], R[OMIP_NU * OMIP_NU];
        int i;
        memset(Q, 0, sizeof Q);
        memset(R, 0, sizeof R);
        for (i = 0; i < OMIP_NX; ++i) Q[i * (OMIP_NX + 1)] = 2.0 * q[i];
        for (i = 0; i < OMIP_NU; ++i) R[i * (OMIP_NU + 1)] = 2.0 * r[i];
        d_ocp_qp_set_Q(k, Q, &c->qp);
        d_ocp_qp_set_R(k, R, &c->qp);
        d_ocp_qp_set_C(k, zeros, &c->qp);
    }
    {
        double PN[OMIP_NX * OMIP_NX];
        for (k = 0; k < OMIP_NX * OMIP_NX; ++k) PN[k] = 2.0 * P[k];
        d_ocp_qp_set_Q(N, PN, &c->qp);
    }
    return c;
}

/* Forget the warm start: the next sample starts from rest at the reference. */
CASADI_SYMBOL_EXPORT void omip_rti_reset(omip_rti *c)
{
    c->has_guess = 0;
}

/* The guess (s_0, u_0, s_1, ..., s_N) into out; 0 when there is none. */
CASADI_SYMBOL_EXPORT int omip_rti_guess(const omip_rti *c, double *out)
{
    if (!c->has_guess) return 0;
    memcpy(out, c->w, sizeof(double) * ((size_t)OMIP_WIDTH * c->N + OMIP_NX));
    return 1;
}

/* HPIPM's status of the last QP (0 solved; 1 maximum iterations; 2 minimum step; 3 NaN). */
CASADI_SYMBOL_EXPORT int omip_rti_qp_status(const omip_rti *c)
{
    return c->qp_status;
}

static double omip_rti_seconds(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) + 1e-9 * (double)(b->tv_nsec - a->tv_nsec);
}

/* The last sample's HPIPM iterations (of its last SQP step; 0 when the unconstrained
 * minimizer answered), its time spent linearizing and solving the QP [s], and 1 when the last
 * QP's answer was the unconstrained minimizer: out[0..3]. */
CASADI_SYMBOL_EXPORT void omip_rti_stats(const omip_rti *c, double *out)
{
    out[0] = c->qp_iter;
    out[1] = c->t_lin;
    out[2] = c->t_qp;
    out[3] = c->unconstrained;
}

/* Whether a QP first tries its unconstrained minimizer (1, the default) or always goes to
 * HPIPM (0: the reference the tests hold the shortcut to). */
CASADI_SYMBOL_EXPORT void omip_rti_set_shortcut(omip_rti *c, int on)
{
    c->shortcut = on != 0;
}

/* The QP's minimizer when none of its inequalities binds, by the Riccati recursion.
 *
 * The QP is convex with R > 0 and Q, P >= 0, so the minimizer of the cost under the dynamics
 * alone (the equality-constrained LQ problem, x_0 fixed) is unique. When it also satisfies
 * every wheel row and angle box (non-strictly), it satisfies the KKT conditions of the whole QP
 * with zero multipliers on the inequalities, so it *is* the QP's solution, exactly, not an
 * approximation: no inequality is dropped. Then HPIPM is not called. When it breaks any
 * inequality, or a pivot of R + B'PB is not positive, it returns 0 and HPIPM solves the QP.
 *
 * Backward, from P_N and p_N (the terminal cost's Hessian and gradient), for k = N-1 .. 0:
 *   H = R + B'PB,  G = B'PA,  h = r + B'(Pb + p),  K = -H^-1 G,  f = -H^-1 h,
 *   P <- Q + A'PA + G'K,  p <- q + A'(Pb + p) + G'f;
 * forward from x_0: u_k = K_k x_k + f_k, x_{k+1} = A x_k + B u_k + b. Matrices column-major.
 * The stage data (A, B, b, D, bounds, q, r) are the ones handed to HPIPM, kept in c. */
static int omip_rti_riccati(omip_rti *c, const double *x0)
{
    enum { NX = OMIP_NX, NU = OMIP_NU, NG = OMIP_NG };
    int N = c->N, k, i, j, l;
    double Pm[NX * NX], pv[NX], x[NX];
    for (i = 0; i < NX * NX; ++i) Pm[i] = 2.0 * c->P[i];
    for (i = 0; i < NX; ++i) pv[i] = c->gq[(size_t)N * NX + i];
    for (k = N - 1; k >= 0; --k) {
        const double *A = c->A + (size_t)k * NX * NX, *B = c->B + (size_t)k * NX * NU;
        const double *b = c->b + (size_t)k * NX;
        double *K = c->K + (size_t)k * NU * NX, *f = c->f + (size_t)k * NU;
        double PA[NX * NX], PB[NX * NU], Pbp[NX], H[NU * NU], G[NU * NX], h[NU], L[NU * NU];
        double Pn[NX * NX], pn[NX];
        for (j = 0; j < NX; ++j)
            for (i = 0; i < NX; ++i) {
                double s = 0.0;
                for (l = 0; l < NX; ++l) s += Pm[i + l * NX] * A[l + j * NX];
                PA[i + j * NX] = s;
            }
        for (j = 0; j < NU; ++j)
            for (i = 0; i < NX; ++i) {
                double s = 0.0;
                for (l = 0; l < NX; ++l) s += Pm[i + l * NX] * B[l + j * NX];
                PB[i + j * NX] = s;
            }
        for (i = 0; i < NX; ++i) {
            double s = pv[i];
            for (l = 0; l < NX; ++l) s += Pm[i + l * NX] * b[l];
            Pbp[i] = s;
        }
        for (i = 0; i < NU; ++i) {
            double s = 0.0;
            for (l = 0; l < NX; ++l) s += B[l + i * NX] * Pbp[l];
            h[i] = c->gr[(size_t)k * NU + i] + s;
            for (j = 0; j < NU; ++j) {
                double t = i == j ? 2.0 * c->r[i] : 0.0;
                for (l = 0; l < NX; ++l) t += B[l + i * NX] * PB[l + j * NX];
                H[i + j * NU] = t;
            }
            for (j = 0; j < NX; ++j) {
                double t = 0.0;
                for (l = 0; l < NX; ++l) t += B[l + i * NX] * PA[l + j * NX];
                G[i + j * NU] = t;
            }
        }
        for (j = 0; j < NU; ++j) {  /* Cholesky H = L L' (lower) */
            double d = H[j + j * NU];
            for (l = 0; l < j; ++l) d -= L[j + l * NU] * L[j + l * NU];
            if (!(d > 0.0)) return 0;
            L[j + j * NU] = sqrt(d);
            for (i = j + 1; i < NU; ++i) {
                double s = H[i + j * NU];
                for (l = 0; l < j; ++l) s -= L[i + l * NU] * L[j + l * NU];
                L[i + j * NU] = s / L[j + j * NU];
            }
        }
        for (j = 0; j <= NX; ++j) {  /* the columns of -H^-1 [G h]: K's, then f */
            double y[NU];
            for (i = 0; i < NU; ++i) {  /* L y = -(G or h) */
                double s = -(j < NX ? G[i + j * NU] : h[i]);
                for (l = 0; l < i; ++l) s -= L[i + l * NU] * y[l];
                y[i] = s / L[i + i * NU];
            }
            for (i = NU - 1; i >= 0; --i) {  /* L' z = y */
                double s = y[i];
                for (l = i + 1; l < NU; ++l) s -= L[l + i * NU] * y[l];
                y[i] = s / L[i + i * NU];
            }
            for (i = 0; i < NU; ++i) {
                if (j < NX) K[i + j * NU] = y[i];
                else f[i] = y[i];
            }
        }
        for (j = 0; j < NX; ++j) {
            for (i = j; i < NX; ++i) {  /* Q + A'PA + G'K, symmetric: the lower half, mirrored */
                double s = i == j ? 2.0 * c->q[i] : 0.0;
                for (l = 0; l < NX; ++l) s += A[l + i * NX] * PA[l + j * NX];
                for (l = 0; l < NU; ++l) s += G[l + i * NU] * K[l + j * NU];
                Pn[i + j * NX] = Pn[j + i * NX] = s;
            }
            {
                double s = c->gq[(size_t)k * NX + j];
                for (l = 0; l < NX; ++l) s += A[l + j * NX] * Pbp[l];
                for (l = 0; l < NU; ++l) s += G[l + j * NU] * f[l];
                pn[j] = s;
            }
        }
        memcpy(Pm, Pn, sizeof Pm);
        memcpy(pv, pn, sizeof pv);
    }
    memcpy(x, x0, sizeof x);
    for (k = 0; k <= N; ++k) {
        double *d = c->dw + (size_t)k * OMIP_WIDTH;
        memcpy(d, x, sizeof x);
        if (k > 0) {  /* the angle boxes on nodes 1 .. N */
            const double *lo = c->lbx + (size_t)k * 2, *hi = c->ubx + (size_t)k * 2;
            if (!(x[c->ia] >= lo[0] && x[c->ia] <= hi[0] && x[c->ib] >= lo[1]
                  && x[c->ib] <= hi[1])) return 0;
        }
        if (k < N) {
            const double *A = c->A + (size_t)k * NX * NX, *B = c->B + (size_t)k * NX * NU;
            const double *K = c->K + (size_t)k * NU * NX, *f = c->f + (size_t)k * NU;
            const double *D = c->D + (size_t)k * NG * NU, *b = c->b + (size_t)k * NX;
            double u[NU], xn[NX];
            for (i = 0; i < NU; ++i) {
                double s = f[i];
                for (l = 0; l < NX; ++l) s += K[i + l * NU] * x[l];
                u[i] = s;
            }
            for (i = 0; i < NG; ++i) {  /* the wheel rows */
                double s = 0.0;
                for (l = 0; l < NU; ++l) s += D[i + l * NG] * u[l];
                if (!(s >= c->lg[(size_t)k * NG + i] && s <= c->ug[(size_t)k * NG + i])) return 0;
            }
            for (i = 0; i < NX; ++i) {
                double s = b[i];
                for (l = 0; l < NX; ++l) s += A[i + l * NX] * x[l];
                for (l = 0; l < NU; ++l) s += B[i + l * NX] * u[l];
                xn[i] = s;
            }
            memcpy(d + NX, u, sizeof u);
            memcpy(x, xn, sizeof x);
        }
    }
    return 1;
}

/* One SQP step at the guess: linearize, solve, add the step. */
static int omip_sqp(omip_rti *c, const double *state, double psi, double nz, const double *ref)
{
    int N = c->N, k, k0, i, j;
    double x0[OMIP_NX];
    struct timespec t0, t1, t2;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k0 = 0; k0 < N; k0 += OMIP_LANES) {  /* every interval at the guess, lanes at a time */
        for (j = 0; j < OMIP_LANES; ++j) {  /* lanes past the last interval repeat it */
            const double *z = c->w + (size_t)(k0 + j < N ? k0 + j : N - 1) * OMIP_WIDTH;
            for (i = 0; i < OMIP_COLS; ++i) c->zin[i * OMIP_LANES + j] = z[i];
            c->psin[j] = psi;
            c->nzin[j] = nz;
        }
        omip_stage_lanes(c->zin, c->pin, c->psin, c->nzin, c->Lin, c->hin, c->rout, c->jout);
        for (j = 0; j < OMIP_LANES && k0 + j < N; ++j) {
            double *row = c->rows + (size_t)(k0 + j) * OMIP_ROWS;
            double *J = c->J + (size_t)(k0 + j) * OMIP_ROWS * OMIP_COLS;
            for (i = 0; i < OMIP_ROWS; ++i) row[i] = c->rout[i * OMIP_LANES + j];
            for (i = 0; i < OMIP_ROWS * OMIP_COLS; ++i) J[i] = c->jout[i * OMIP_LANES + j];
        }
    }
    for (k = 0; k <= N; ++k) {  /* the QP's stage data */
        const double *s = c->w + (size_t)k * OMIP_WIDTH, *sr = ref + (size_t)k * OMIP_WIDTH;
        double *qv = c->gq + (size_t)k * OMIP_NX;
        if (k < N) {
            const double *row = c->rows + (size_t)k * OMIP_ROWS;
            const double *J = c->J + (size_t)k * OMIP_ROWS * OMIP_COLS;
            double *A = c->A + (size_t)k * OMIP_NX * OMIP_NX, *B = c->B + (size_t)k * OMIP_NX * OMIP_NU;
            double *D = c->D + (size_t)k * OMIP_NG * OMIP_NU;
            double *lg = c->lg + (size_t)k * OMIP_NG, *ug = c->ug + (size_t)k * OMIP_NG;
            double *rv = c->gr + (size_t)k * OMIP_NU;
            for (j = 0; j < OMIP_NX; ++j)       /* J is column-major, OMIP_ROWS rows */
                for (i = 0; i < OMIP_NX; ++i) A[i + j * OMIP_NX] = J[i + j * OMIP_ROWS];
            for (j = 0; j < OMIP_NU; ++j) {
                for (i = 0; i < OMIP_NX; ++i) B[i + j * OMIP_NX] = J[i + (OMIP_NX + j) * OMIP_ROWS];
                for (i = 0; i < OMIP_NG; ++i)
                    D[i + j * OMIP_NG] = J[OMIP_NX + i + (OMIP_NX + j) * OMIP_ROWS];
            }
            memcpy(c->b + (size_t)k * OMIP_NX, row, sizeof(double) * OMIP_NX);
            for (i = 0; i < OMIP_NG; ++i) {
                lg[i] = -c->fmax - row[OMIP_NX + i];
                ug[i] = c->fmax - row[OMIP_NX + i];
            }
            for (i = 0; i < OMIP_NU; ++i) rv[i] = 2.0 * c->r[i] * (s[OMIP_NX + i] - sr[OMIP_NX + i]);
            for (i = 0; i < OMIP_NX; ++i) qv[i] = 2.0 * c->q[i] * (s[i] - sr[i]);
        } else {  /* the terminal cost 2 P (s_N - r_N) */
            for (i = 0; i < OMIP_NX; ++i) {
                qv[i] = 0.0;
                for (j = 0; j < OMIP_NX; ++j) qv[i] += 2.0 * c->P[i + j * OMIP_NX] * (s[j] - sr[j]);
            }
        }
        if (k == 0) {
            for (i = 0; i < OMIP_NX; ++i) x0[i] = state[i] - s[i];
        } else {
            double *lo = c->lbx + (size_t)k * 2, *hi = c->ubx + (size_t)k * 2;
            lo[0] = -c->bound - s[c->ia];
            hi[0] = c->bound - s[c->ia];
            lo[1] = -c->bound - s[c->ib];
            hi[1] = c->bound - s[c->ib];
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    c->unconstrained = c->shortcut && omip_rti_riccati(c, x0);
    if (c->unconstrained) {
        c->qp_status = 0;
        c->qp_iter = 0;
    } else {
        for (k = 0; k <= N; ++k) {  /* HPIPM's QP from the same data */
            if (k < N) {
                d_ocp_qp_set_A(k, c->A + (size_t)k * OMIP_NX * OMIP_NX, &c->qp);
                d_ocp_qp_set_B(k, c->B + (size_t)k * OMIP_NX * OMIP_NU, &c->qp);
                d_ocp_qp_set_b(k, c->b + (size_t)k * OMIP_NX, &c->qp);
                d_ocp_qp_set_D(k, c->D + (size_t)k * OMIP_NG * OMIP_NU, &c->qp);
                d_ocp_qp_set_lg(k, c->lg + (size_t)k * OMIP_NG, &c->qp);
                d_ocp_qp_set_ug(k, c->ug + (size_t)k * OMIP_NG, &c->qp);
                d_ocp_qp_set_r(k, c->gr + (size_t)k * OMIP_NU, &c->qp);
            }
            d_ocp_qp_set_q(k, c->gq + (size_t)k * OMIP_NX, &c->qp);
            d_ocp_qp_set_lbx(k, k == 0 ? x0 : c->lbx + (size_t)k * 2, &c->qp);
            d_ocp_qp_set_ubx(k, k == 0 ? x0 : c->ubx + (size_t)k * 2, &c->qp);
        }
        if (c->N2 < N) {
            d_part_cond_qp_cond(&c->qp, &c->qp2, &c->carg, &c->cws);
            d_ocp_qp_ipm_solve(&c->qp2, &c->sol2, &c->arg, &c->ws);
            d_part_cond_qp_expand_sol(&c->qp, &c->sol2, &c->sol, &c->carg, &c->cws);
        } else {
            d_ocp_qp_ipm_solve(&c->qp, &c->sol, &c->arg, &c->ws);
        }
        d_ocp_qp_ipm_get_status(&c->ws, &c->qp_status);
        d_ocp_qp_ipm_get_iter(&c->ws, &c->qp_iter);
    }
    clock_gettime(CLOCK_MONOTONIC, &t2);
    c->t_lin += omip_rti_seconds(&t0, &t1);
    c->t_qp += omip_rti_seconds(&t1, &t2);
    if (c->qp_status != 0) return OMIP_RTI_QP;
    for (k = 0; !c->unconstrained && k <= N; ++k) {
        double *d = c->dw + (size_t)k * OMIP_WIDTH;
        d_ocp_qp_sol_get_x(k, &c->sol, d);
        if (k < N) d_ocp_qp_sol_get_u(k, &c->sol, d + OMIP_NX);
    }
    for (k = 0; k < OMIP_WIDTH * N + OMIP_NX; ++k) {
        if (!omip_rti_finite(c->dw[k])) { c->qp_status = 3; return OMIP_RTI_QP; }
    }
    for (k = 0; k < OMIP_WIDTH * N + OMIP_NX; ++k) c->w[k] += c->dw[k];
    return 0;
}

/* One sample of the NMPC (omip.model.nmpc.Nmpc.__call__): the first force of the new guess
 * into force (zeros unless 0 is returned). ref: (s_0, u_0, ..., s_N) to track. */
CASADI_SYMBOL_EXPORT int omip_rti_sample(omip_rti *c, const double *state, double psi, double nz,
                                         const double *ref, double *force)
{
    int N = c->N, iterations = 1, k, status = 0;
    size_t size = (size_t)OMIP_WIDTH * N + OMIP_NX;
    force[0] = force[1] = 0.0;
    c->t_lin = c->t_qp = 0.0;
    c->qp_iter = 0;
    for (k = 0; k < OMIP_NX; ++k)
        if (!omip_rti_finite(state[k])) { c->has_guess = 0; return OMIP_RTI_STATE; }
    if (!c->has_guess) {  /* from the reference, the first state measured */
        memcpy(c->w, ref, sizeof(double) * size);
        memcpy(c->w, state, sizeof(double) * OMIP_NX);
        iterations = c->warm_up;
    } else {  /* shift by one interval; repeat the last input and state */
        memmove(c->w, c->w + OMIP_WIDTH, sizeof(double) * (size - OMIP_WIDTH));
        memcpy(c->w + size - OMIP_WIDTH, c->w + size - 2 * OMIP_WIDTH,
               sizeof(double) * OMIP_WIDTH);  /* the old (u_{N-1}, s_N), now one back */
    }
    c->has_guess = 1;
    for (k = 0; k < iterations; ++k) {
        status = omip_sqp(c, state, psi, nz, ref);
        if (status) break;
    }
    if (status) {
        c->has_guess = 0;
        return status;
    }
    force[0] = c->w[OMIP_NX];
    force[1] = c->w[OMIP_NX + 1];
    return 0;
}

/* The whole sampled closed loop of omip.run.sampled.nmpc_loop, one call per run: measure
 * (OMIP_STEP's measurements at zero force, unless true_state), the heading law's moment
 * (OMIP_YAW, when hold), one NMPC sample, one control period of the robot; it stops at the
 * first event. Inputs: samples; w0 (OMIP_NW); P, H (the loop's parameter and hardware
 * vectors); noise (2 per sample); ref (rows (s_j, u_j) of OMIP_WIDTH for j = k .. k+N at sample
 * k, ref_stride OMIP_WIDTH, or one window and ref_stride 0); path (x, y of the reference per
 * sample, or NULL) and off_path; yaw_p (3) and psi_ref (the heading law's gains and heading); sel (where the NMPC's 8 states sit in the loop's
 * state), meas (where the 4 measurements go among them), ipsi, ipsidot. Outputs: states
 * (OMIP_NW per sample, from w0), rows (OMIP_NY per sample), times (each sample's NMPC time
 * [s]), final (the loop's state after the last sample), out = (last sample, status code, QP
 * status, samples stored). The status code is the signal row's (a fall, a guard trip, ...), 6
 * for a QP the solver did not solve, 7 off the path. */
CASADI_SYMBOL_EXPORT int omip_rti_loop(omip_rti *c, long long samples, const double *w0,
                                       const double *P, const double *H, const double *noise,
                                       const double *ref, long long ref_stride,
                                       const double *path, double off_path, int true_state,
                                       int hold, const double *yaw_p, double psi_ref,
                                       const int *sel,
                                       const int *meas, int ipsi, int ipsidot, double *states,
                                       double *rows, double *times, double *final,
                                       long long *out)
{
    const casadi_real *arg[OMIP_SZ_ARG];
    casadi_real *res[OMIP_SZ_RES];
    double w[OMIP_NW], nxt[OMIP_NW], y[OMIP_NY], m[OMIP_NM], seen[OMIP_NX], zero[2] = {0, 0};
    double force[2], yawin[2], nz;
    long long k, last = samples - 1, code = 0;
    int i, status;
    struct timespec t0, t1;
    if (samples < 1) return OMIP_RTI_MEMORY;  /* a run is at least one sample */
    memcpy(w, w0, sizeof w);
    memcpy(states, w0, sizeof w);
    out[2] = 0;
    for (k = 0; k < samples; ++k) {
        for (i = 0; i < OMIP_NX; ++i) seen[i] = w[sel[i]];
        if (!true_state) {  /* the measured angles and filtered rates */
            arg[0] = w; arg[1] = P; arg[2] = H; arg[3] = noise + 2 * k; arg[4] = zero;
            res[0] = nxt; res[1] = y; res[2] = m;
            if (OMIP_STEP(arg, res, c->iw, c->work, 0)) return OMIP_RTI_EVAL;
            for (i = 0; i < 4; ++i) seen[meas[i]] = m[i];
        }
        nz = 0.0;
        if (hold) {
            yawin[0] = w[ipsi];
            yawin[1] = w[ipsidot];
            arg[0] = yawin; arg[1] = &psi_ref; arg[2] = yaw_p;
            res[0] = &nz;
            if (OMIP_YAW(arg, res, c->iw, c->work, 0)) return OMIP_RTI_EVAL;
        }
        clock_gettime(CLOCK_MONOTONIC, &t0);
        status = omip_rti_sample(c, seen, w[ipsi], nz, ref + k * ref_stride, force);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        times[k] = omip_rti_seconds(&t0, &t1);
        if (status == OMIP_RTI_EVAL || status == OMIP_RTI_MEMORY) return status;
        arg[0] = w; arg[1] = P; arg[2] = H; arg[3] = noise + 2 * k; arg[4] = force;
        res[0] = nxt; res[1] = y; res[2] = m;
        if (OMIP_STEP(arg, res, c->iw, c->work, 0)) return OMIP_RTI_EVAL;
        memcpy(rows + k * OMIP_NY, y, sizeof y);
        if (status) {  /* the QP (or a state that is not finite) ends the run */
            last = k;
            code = 6;
            out[2] = status == OMIP_RTI_STATE ? -1 : c->qp_status;
            break;
        }
        if (y[OMIP_NY - 1] != 0.0) {
            last = k;
            code = (long long)y[OMIP_NY - 1];
            break;
        }
        if (path) {  /* sel[0], sel[1]: x and y, the NMPC state's first two */
            double dx = w[sel[0]] - path[2 * k], dy = w[sel[1]] - path[2 * k + 1];
            if (sqrt(dx * dx + dy * dy) > off_path) {
                last = k;
                code = 7;
                break;
            }
        }
        if (k < samples - 1) memcpy(states + (k + 1) * OMIP_NW, nxt, sizeof nxt);
        memcpy(w, nxt, sizeof w);
    }
    memcpy(final, w, sizeof w);
    out[0] = last;
    out[1] = code;
    out[3] = last + 1;
    return 0;
}
