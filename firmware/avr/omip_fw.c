/* The reference firmware's portable core (omip_fw.h). */
#include "omip_fw.h"

#if OMIP_BOARD_N_WHEELS != OMIP_N_WHEELS
#error "omip_board.h and omip.h come from different generated trees"
#endif

/* a Q24 value in Q32 */
#define Q24(v) ((int64_t)(v) * 256)
#define PI_Q32 INT64_C(13493037705)      /* pi 2^32, rounded */
#define HALF_PI_Q30 INT64_C(1686629713)  /* pi/2 2^30, rounded */
#define RATE_LIMIT (INT32_C(1) << 29)    /* 32 rad/s or m/s in Q24: beyond, no sensor */

#if OMIP_FW_RATE_HZ < 1 || OMIP_FW_RATE_HZ > 10000
#error "OMIP_FW_RATE_HZ is out of range: allowed whole hertz in [1, 10000]"
#endif

/* The period's constants from the build's rate (integer constant expressions: exact on every
 * target; a compiler's floating point would round them differently on each) */
#define DT_Q24 (((INT64_C(1) << 24) + OMIP_FW_RATE_HZ / 2) / OMIP_FW_RATE_HZ)
#define PER_DT_Q16 ((int64_t)OMIP_FW_RATE_HZ << 16)
#define TAU_RATE ((int64_t)OMIP_BOARD_RATE_TAU_US * OMIP_FW_RATE_HZ) /* tau / T, in 1e-6 */
#define FILTER_Q20 (((INT64_C(1000000) << 20) + (INT64_C(1000000) + TAU_RATE) / 2) \
                    / (INT64_C(1000000) + TAU_RATE))

static const int32_t odometry[3][OMIP_FW_N] = OMIP_BOARD_ODOMETRY_Q;
static const omip_params robot_defaults = OMIP_ROBOT_DEFAULTS;

/* The 64-bit helpers are out of line: each 64-bit operation is tens of bytes of AVR code, and
 * written out at every use they made omip_fw_step 12 KB (5.5 KB so), flash the fixed-point
 * controller's inline products need (docs/firmware.rst). */

/* a x b, both within 32 bits: the widening multiply (far cheaper than 64 x 64 on AVR) */
__attribute__((noinline)) static int64_t mul32(int32_t a, int32_t b)
{
    return (int64_t)a * b;
}

__attribute__((noinline)) static int64_t clamp64(int64_t v, int64_t lim)
{
    return v > lim ? lim : (v < -lim ? -lim : v);
}

/* v 2^-shift, rounded to nearest (an arithmetic shift: gcc on every target) */
__attribute__((noinline)) static int64_t shr(int64_t v, int shift)
{
    return (v + (INT64_C(1) << (shift - 1))) >> shift;
}

#ifndef OMIP_FW_FLOAT
/* a Q32 value in Q frac (frac <= 32), saturated to int32 */
static int32_t to_q(int64_t v32, int frac)
{
    const int64_t v = frac < 32 ? shr(v32, 32 - frac) : v32;
    return (int32_t)clamp64(v, INT64_C(2147483647));
}
#endif

#if OMIP_BOARD_POT_PER_CODE > INT32_MAX || OMIP_BOARD_GYRO_PER_CODE > INT32_MAX \
    || OMIP_BOARD_POT_PER_CODE < -INT32_MAX || OMIP_BOARD_GYRO_PER_CODE < -INT32_MAX
#error "a sensor's step per code is beyond 32 bits in Q32"
#endif

static int64_t angle_q32(uint16_t code)
{
    return mul32((int32_t)OMIP_BOARD_POT_PER_CODE, code) + OMIP_BOARD_POT_AT_CODE0;
}

/* a change over one period (Q32, within half a unit after the clamp) over the period: Q24 */
static int32_t per_period(int64_t change)
{
    const int32_t c = (int32_t)clamp64(change, INT32_MAX);
    return (int32_t)clamp64(shr(mul32(c, (int32_t)PER_DT_Q16), 24), RATE_LIMIT);
}

/* the filtered backward difference: rate += a ((now - last) / T - rate), rate in Q24 */
static int32_t filtered(int32_t rate, int64_t change)
{
    return rate + (int32_t)shr(mul32((int32_t)FILTER_Q20, per_period(change) - rate), 20);
}

/* a Q frac value (frac >= 0) in Q32, saturated */
static int64_t to_q32(int64_t v, int frac)
{
    if (frac > 32) {
        return shr(v, frac - 32);
    }
    const int64_t scale = INT64_C(1) << (32 - frac);
    return clamp64(v, INT64_MAX / scale) * scale;
}

/* sin t for t in [-pi/2, pi/2], Q30 in and out: Taylor to t^13 by Horner's rule in Q28 (every
 * factor within 32 bits), each division by (2k)(2k+1) a product with its rounded reciprocal (a
 * 64-bit division costs thousands of cycles on an 8-bit core); error under 1e-8 */
static int64_t sin_q30(int64_t t)
{
    /* 2^28 / ((2k)(2k+1)), rounded, k = 6 .. 1 */
    static const int32_t inv[6] = {1720740, 2440322, 3728270, 6391320, 13421773, 44739243};
    const int32_t t28 = (int32_t)shr(t, 2);
    const int32_t t2 = (int32_t)shr(mul32(t28, t28), 28); /* t^2 <= 2.47: Q28 fits */
    int32_t s = INT32_C(1) << 28;
    for (int k = 0; k < 6; ++k) {
        s = (INT32_C(1) << 28) - (int32_t)shr(mul32((int32_t)shr(mul32(t2, s), 28), inv[k]), 28);
    }
    return shr(mul32((int32_t)t, s), 28);
}

/* cos and sin of psi in [-pi, pi) (Q32), Q30 */
static void cos_sin(int64_t psi, int64_t *c, int64_t *s)
{
    int64_t t = shr(psi, 2); /* Q30 */
    int64_t sign = 1;
    if (t > HALF_PI_Q30) {  /* sin(pi - t) = sin t, cos(pi - t) = -cos t */
        t = 2 * HALF_PI_Q30 - t;
        sign = -1;
    } else if (t < -HALF_PI_Q30) {
        t = -2 * HALF_PI_Q30 - t;
        sign = -1;
    }
    *s = sin_q30(t);
    *c = sign * sin_q30(HALF_PI_Q30 - (t < 0 ? -t : t));
}

static int64_t wrap_pi(int64_t psi)
{
    while (psi >= PI_Q32) {
        psi -= 2 * PI_Q32;
    }
    while (psi < -PI_Q32) {
        psi += 2 * PI_Q32;
    }
    return psi;
}

static int rail(uint16_t code)
{
    return code == 0 || code >= OMIP_FW_ADC_TOP;
}

void omip_fw_init(omip_fw *fw, const omip_fw_inputs *in)
{
    const int32_t l = (int32_t)(robot_defaults.l * (omip_real)(INT32_C(1) << 27));
    fw->alpha = (int32_t)shr(angle_q32(in->pot_alpha), 2);
    fw->beta = (int32_t)shr(angle_q32(in->pot_beta), 2);
    fw->alphadot = fw->betadot = 0;
    fw->psi = fw->x = fw->y = fw->xdot = fw->ydot = 0;
    for (int k = 0; k < OMIP_FW_N; ++k) {
        fw->count[k] = in->count[k];
    }
    fw->lhat_x = fw->lhat_y = l; /* Q27: the robot's l, the adaptive law's first guess */
    for (int k = 0; k < 4; ++k) {
        fw->ref[k] = 0;
    }
    fw->code[0] = in->pot_alpha;
    fw->code[1] = in->pot_beta;
    fw->same[0] = fw->same[1] = 0;
    fw->status = 0;
}

void omip_fw_fault(omip_fw *fw, uint8_t bits)
{
    fw->status = (uint8_t)(fw->status | (bits & OMIP_FW_FAULTS));
}

/* the sensors into the state kept between periods */
static void sense(omip_fw *fw, const omip_fw_inputs *in)
{
    const int64_t a = angle_q32(in->pot_alpha), b = angle_q32(in->pot_beta);
    const int32_t psidot = (int32_t)clamp64(
        shr(mul32((int32_t)OMIP_BOARD_GYRO_PER_CODE, in->gyro) + OMIP_BOARD_GYRO_AT_CODE0, 8),
        RATE_LIMIT); /* Q24 */
    int64_t ds[3] = {0, 0, 0}, c, s;
    fw->alphadot = filtered(fw->alphadot, a - ((int64_t)fw->alpha << 2));
    fw->betadot = filtered(fw->betadot, b - ((int64_t)fw->beta << 2));
    fw->alpha = (int32_t)clamp64(shr(a, 2), INT64_C(2147483647));
    fw->beta = (int32_t)clamp64(shr(b, 2), INT64_C(2147483647));
    for (int k = 0; k < OMIP_FW_N; ++k) {
        /* the edges since the last period, wrap-safe */
        const int32_t d = (int32_t)((uint32_t)in->count[k] - (uint32_t)fw->count[k]);
        fw->count[k] = in->count[k];
        for (int i = 0; i < 3; ++i) {
            ds[i] += mul32(odometry[i][k], d);
        }
    }
    /* the heading over the period, and the displacement turned at its middle */
    const int64_t turn = shr(mul32(psidot, (int32_t)DT_Q24), 16); /* Q24 Q24 -> Q32 */
    cos_sin(wrap_pi(fw->psi + turn / 2), &c, &s);
    fw->psi = wrap_pi(fw->psi + turn);
    fw->psidot = psidot;
    /* in Q32 m, within half a metre a period (32 bits) */
    const int32_t bx = (int32_t)clamp64(to_q32(ds[0], OMIP_BOARD_ODOMETRY_FRAC), INT32_MAX);
    const int32_t by = (int32_t)clamp64(to_q32(ds[1], OMIP_BOARD_ODOMETRY_FRAC), INT32_MAX);
    const int32_t ci = (int32_t)c, si = (int32_t)s;
    const int64_t dx = shr(mul32(ci, bx) - mul32(si, by), 30);
    const int64_t dy = shr(mul32(si, bx) + mul32(ci, by), 30);
    fw->x += dx;
    fw->y += dy;
    fw->xdot = per_period(dx);
    fw->ydot = per_period(dy);
    const uint16_t codes[2] = {in->pot_alpha, in->pot_beta};
    for (int i = 0; i < 2; ++i) {
        fw->same[i] = codes[i] == fw->code[i] ? (uint16_t)(fw->same[i] + 1) : 0;
        fw->code[i] = codes[i];
        if (fw->same[i] >= OMIP_FW_STUCK_PERIODS) {
            fw->status |= OMIP_FW_ADC_STUCK;
        }
    }
    if (rail(in->pot_alpha) || rail(in->pot_beta)) {
        fw->status |= OMIP_FW_POT_RAIL;
    }
    if (rail(in->gyro)) {
        fw->status |= OMIP_FW_GYRO_RAIL;
    }
}

static uint8_t from_controller(int st)
{
    uint8_t out = 0;
    if (st & OMIP_FAULT_ENVELOPE) {
        out |= OMIP_FW_ENVELOPE;
    }
    if (st & (OMIP_FAULT_NONFINITE | OMIP_FAULT_PARAMS | OMIP_FAULT_NULL)) {
        out |= OMIP_FW_CONTROLLER;
    }
    if (st & OMIP_FAULT_SATURATED) {
        out |= OMIP_FW_SATURATED;
    }
    return out;
}

#ifndef OMIP_FW_FLOAT

#if OMIP_FW_LAW == OMIP_LAW_OUTER
#define DUTY(k) OMIP_Q_OUTER_FRAC_OUT_DUTY_##k
#elif OMIP_FW_LAW == OMIP_LAW_LQR
#define DUTY(k) OMIP_Q_LQR_FRAC_OUT_DUTY_##k
#elif OMIP_FW_LAW == OMIP_LAW_ADAPTIVE
#define DUTY(k) OMIP_Q_FRAC_OUT_DUTY_##k
#else
#error "OMIP_FW_LAW is one of OMIP_LAW_OUTER, OMIP_LAW_LQR, OMIP_LAW_ADAPTIVE"
#endif
#if OMIP_FW_N == 3
static const uint8_t duty_frac[3] = {DUTY(0), DUTY(1), DUTY(2)};
#elif OMIP_FW_N == 4
static const uint8_t duty_frac[4] = {DUTY(0), DUTY(1), DUTY(2), DUTY(3)};
#else
#error "the reference firmware drives 3 or 4 motors"
#endif
#if OMIP_Q_FRAC_DT < 24 || OMIP_Q_FRAC_ALPHA > 32
#error "omip_fixed.h's formats are not those this core converts to"
#endif

/* a Q frac duty cycle in [-1, 1] as a signed compare value, rounded */
static int16_t compare(int32_t duty, uint8_t frac)
{
    const int64_t c = shr((int64_t)duty * OMIP_FW_PWM_TOP, frac);
    return (int16_t)clamp64(c, OMIP_FW_PWM_TOP);
}

static uint8_t control(omip_fw *fw, int16_t pwm[OMIP_FW_N])
{
    const omip_q_state s = {
        to_q((int64_t)fw->alpha << 2, OMIP_Q_FRAC_ALPHA), to_q(Q24(fw->alphadot), OMIP_Q_FRAC_ALPHADOT),
        to_q((int64_t)fw->beta << 2, OMIP_Q_FRAC_BETA), to_q(Q24(fw->betadot), OMIP_Q_FRAC_BETADOT),
        fw->lhat_x, fw->lhat_y, to_q(fw->psi, OMIP_Q_FRAC_PSI),
        to_q(Q24(fw->psidot), OMIP_Q_FRAC_PSIDOT)};
    const omip_q_reference ref = {{0, 0, 0}, {0, 0, 0}, 0}; /* upright, heading 0 */
#if OMIP_FW_LAW != OMIP_LAW_LQR
    const int32_t dt = (int32_t)(DT_Q24 << (OMIP_Q_FRAC_DT - 24));
#endif
    omip_q_command cmd;
    int32_t duty[OMIP_FW_N];
    int st;
#if OMIP_FW_LAW == OMIP_LAW_ADAPTIVE
    const int32_t velocity[2] = {to_q(Q24(fw->xdot), OMIP_Q_FRAC_VELOCITY_0),
                                 to_q(Q24(fw->ydot), OMIP_Q_FRAC_VELOCITY_1)};
    st = omip_q_period(&s, &ref, velocity, dt, &cmd, duty);
    fw->lhat_x = cmd.lhat_x;
    fw->lhat_y = cmd.lhat_y;
#else
    const omip_q_platform pl = {to_q(fw->x, OMIP_Q_FRAC_X), to_q(fw->y, OMIP_Q_FRAC_Y),
                                to_q(Q24(fw->xdot), OMIP_Q_FRAC_XDOT),
                                to_q(Q24(fw->ydot), OMIP_Q_FRAC_YDOT)};
#if OMIP_FW_LAW == OMIP_LAW_OUTER
    const omip_q_filter f = {fw->ref[0], fw->ref[1], fw->ref[2], fw->ref[3]};
    omip_q_filter next;
    st = omip_q_outer_period(&s, &pl, &f, &ref, dt, &cmd, duty, &next);
    fw->ref[0] = next.ref_x;
    fw->ref[1] = next.refdot_x;
    fw->ref[2] = next.ref_y;
    fw->ref[3] = next.refdot_y;
#else
    st = omip_q_lqr_period(&s, &pl, &ref, &cmd, duty);
#endif
#endif
    for (int k = 0; k < OMIP_FW_N; ++k) {
        pwm[k] = compare(duty[k], duty_frac[k]);
    }
    return from_controller(st);
}

#else /* OMIP_FW_FLOAT: omip_period in omip_real (single precision with OMIP_SINGLE) */

static omip_real real(int64_t v32)
{
    return (omip_real)v32 * (omip_real)(1.0 / 4294967296.0);
}

static uint8_t control(omip_fw *fw, int16_t pwm[OMIP_FW_N])
{
    static omip_controller ctl;
    static int ready;
    omip_params p = robot_defaults;
    omip_state s = {0};
    const omip_reference ref = OMIP_REFERENCE_UPRIGHT;
    omip_command cmd;
    omip_real velocity[2], duty[OMIP_FW_N];
    p.law = OMIP_FW_LAW;
    if (!ready) {
        if (omip_init(&p, &ctl) != OMIP_OK) {
            return OMIP_FW_CONTROLLER;
        }
        ready = 1;
    }
    s.alpha = real((int64_t)fw->alpha << 2);
    s.beta = real((int64_t)fw->beta << 2);
    s.alphadot = real(Q24(fw->alphadot));
    s.betadot = real(Q24(fw->betadot));
    s.lhat_x = (omip_real)fw->lhat_x / (omip_real)(INT32_C(1) << 27);
    s.lhat_y = (omip_real)fw->lhat_y / (omip_real)(INT32_C(1) << 27);
    s.psi = real(fw->psi);
    s.psidot = real(Q24(fw->psidot));
    s.x = real(fw->x);
    s.y = real(fw->y);
    s.xdot = velocity[0] = real(Q24(fw->xdot));
    s.ydot = velocity[1] = real(Q24(fw->ydot));
    s.ref_x = (omip_real)fw->ref[0] / (omip_real)(INT32_C(1) << 30);
    s.refdot_x = (omip_real)fw->ref[1] / (omip_real)(INT32_C(1) << 30);
    s.ref_y = (omip_real)fw->ref[2] / (omip_real)(INT32_C(1) << 30);
    s.refdot_y = (omip_real)fw->ref[3] / (omip_real)(INT32_C(1) << 30);
    const int st = omip_period(&ctl, &s, &ref, velocity, (omip_real)1 / (omip_real)OMIP_FW_RATE_HZ,
                               &cmd, duty);
    fw->lhat_x = (int32_t)(cmd.lhat_x * (omip_real)(INT32_C(1) << 27));
    fw->lhat_y = (int32_t)(cmd.lhat_y * (omip_real)(INT32_C(1) << 27));
    fw->ref[0] = (int32_t)(cmd.ref_x * (omip_real)(INT32_C(1) << 30));
    fw->ref[1] = (int32_t)(cmd.refdot_x * (omip_real)(INT32_C(1) << 30));
    fw->ref[2] = (int32_t)(cmd.ref_y * (omip_real)(INT32_C(1) << 30));
    fw->ref[3] = (int32_t)(cmd.refdot_y * (omip_real)(INT32_C(1) << 30));
    for (int k = 0; k < OMIP_FW_N; ++k) {
        const omip_real c = duty[k] * (omip_real)OMIP_FW_PWM_TOP;
        pwm[k] = (int16_t)(c < 0 ? c - (omip_real)0.5 : c + (omip_real)0.5);
    }
    return from_controller(st);
}

#endif

uint8_t omip_fw_step(omip_fw *fw, const omip_fw_inputs *in, omip_fw_outputs *out)
{
    sense(fw, in);
    uint8_t flags = 0;
    if (!(fw->status & OMIP_FW_FAULTS)) {
        flags = control(fw, out->pwm);
        fw->status = (uint8_t)(fw->status | (flags & OMIP_FW_FAULTS));
    }
    if (fw->status & OMIP_FW_FAULTS) {  /* latched: the motors stay stopped */
        for (int k = 0; k < OMIP_FW_N; ++k) {
            out->pwm[k] = 0;
        }
        flags = 0;
    }
    out->status = (uint8_t)(fw->status | (flags & OMIP_FW_SATURATED));
    return out->status;
}

void omip_fw_state(const omip_fw *fw, int64_t out[10])
{
    const int64_t v[10] = {(int64_t)fw->alpha << 2, Q24(fw->alphadot), (int64_t)fw->beta << 2,
                           Q24(fw->betadot), fw->psi, Q24(fw->psidot), fw->x, fw->y,
                           Q24(fw->xdot), Q24(fw->ydot)};
    for (int i = 0; i < 10; ++i) {
        out[i] = v[i];
    }
}
