/* Test driver (hand-written, not generated): random and absurd inputs to omip_control_step.
 *
 * Usage: fuzz_step N SEED. Every call must return a finite command with |F_w[i]| <=
 * force_max and the estimates in [l_min, l_max] (valid parameters), and a fault bit
 * whenever an input is outside its documented range. The ranges
 * come from fuzz_ranges.h, which the test writes from the generator's one table of them.
 * The checks here read the representation of each value, so they hold under -ffast-math.
 * Prints "fuzz: N calls, V violations" and exits 1 on any violation. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "omip.h"
#include "fuzz_ranges.h"

static uint64_t rng_state;
static int wild; /* this call: absurd values allowed */

static uint64_t next_u64(void) /* splitmix64 */
{
    uint64_t z = (rng_state += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static double uniform(void)
{
    return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0);
}

static int bits_finite(omip_real v)
{
    unsigned char b[sizeof v];
    size_t hi = sizeof v - 1; /* little- or big-endian: find the exponent byte pair */
    unsigned int e;
    const unsigned int one = 1;
    memcpy(b, &v, sizeof v);
    if (*(const unsigned char *)&one == 1) { /* little-endian */
        e = ((unsigned int)b[hi] << 8) | b[hi - 1];
    } else {
        e = ((unsigned int)b[0] << 8) | b[1];
    }
    return sizeof v == 8 ? ((e >> 4) & 0x7ff) != 0x7ff : ((e >> 7) & 0xff) != 0xff;
}

static double absurd(void)
{
    static const double pool[] = {0.0, -0.0, 1e308, -1e308, 1e38, -1e38, 4.9e-324,
                                  -4.9e-324, 1.4e-45, 2.2e-308, 1e-300, 3.4e38, -3.4e38,
                                  1.5707963267948966, -1.5707963267948966,
                                  1.5707963267948968, 1.5000001, -1.5000001, 1e6, -1.0};
    const unsigned n = (unsigned)(sizeof pool / sizeof pool[0]);
    const unsigned k = (unsigned)(next_u64() % (n + 3));
    if (k == n) {
        return (double)NAN;
    }
    if (k == n + 1) {
        return (double)INFINITY;
    }
    if (k == n + 2) {
        return -(double)INFINITY;
    }
    return pool[k];
}

/* ordinary values; in a wild call, absurd ones a fifth of the time */
static omip_real value(double lo, double hi)
{
    return (omip_real)(wild && uniform() < 0.2 ? absurd() : lo + (hi - lo) * uniform());
}

static int in_range(omip_real v, double lo, int lo_closed, double hi, int hi_closed)
{
    if (!bits_finite(v)) {
        return 0;
    }
    return (lo_closed ? v >= lo : v > lo) && (hi_closed ? v <= hi : v < hi);
}

static int params_in_range(const omip_params *p)
{
    int ok = 1;
#define CHECK(field, lo, lo_closed, hi, hi_closed) \
    ok = ok && in_range(p->field, (double)(lo), lo_closed, (double)(hi), hi_closed);
    OMIP_FUZZ_RANGES(CHECK)
#undef CHECK
    return ok;
}

/* Whether omip_init's step constants for in-range parameters are all finite (in range, a
 * subnormal V_s still gives an infinite 1/V_s: omip_init must then refuse the parameters). */
static int constants_finite(const omip_params *p)
{
    omip_controller ctl;
    size_t i;
    if (omip_init(p, &ctl) == OMIP_OK) {
        return 1;  /* accepted: a non-finite constant would show in the command */
    }
    for (i = 0; i < sizeof ctl.k / sizeof ctl.k[0]; ++i) {
        if (!bits_finite(ctl.k[i])) {
            return 0;
        }
    }
    return 1;
}

static void random_params(omip_params *p)
{
#define DRAW(field, lo, lo_closed, hi, hi_closed) \
    p->field = wild && uniform() < 0.2 ? (omip_real)absurd() \
                    : (omip_real)((double)(lo) + ((double)(hi) - (double)(lo)) \
                                  * (uniform() < 0.5 ? uniform() : 1e-3 * uniform()));
    OMIP_FUZZ_RANGES(DRAW)
#undef DRAW
    (void)0;
}

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 1000000L;
    long call, violations = 0, faults = 0;
    rng_state = argc > 2 ? (uint64_t)strtoull(argv[2], 0, 10) : 1;
    for (call = 0; call < n; ++call) {
        omip_params p;
        omip_state s;
        omip_reference r;
        omip_command c;
        omip_real dt, *fields[8];
        int status, k, want, params_valid;
        wild = uniform() < 0.5;
        memset(&p, 0, sizeof p); /* nothing read uninitialized: the fields below overwrite */
        memset(&s, 0, sizeof s); /* these, and the platform's are the adaptive law's zeros */
        random_params(&p);
        p.law = OMIP_LAW_ADAPTIVE; /* not a range of the table: set, never left to the stack */
        if (uniform() < 0.5) { /* the estimates inside [l_min, l_max] most of the time */
            p.l_max = p.l_min + (p.l_max - p.l_min) * (omip_real)uniform();
        }
        s.alpha = value(-1.3, 1.3);
        s.alphadot = value(-50.0, 50.0);
        s.beta = value(-1.3, 1.3);
        s.betadot = value(-50.0, 50.0);
        s.lhat_x = uniform() < 0.2 ? value(0.0, 3.0) : p.l_min + (p.l_max - p.l_min) * value(0, 1);
        s.lhat_y = uniform() < 0.2 ? value(0.0, 3.0) : p.l_min + (p.l_max - p.l_min) * value(0, 1);
        s.psi = uniform() < 0.5 ? OMIP_R(0.0) : value(-4.0, 4.0);
        s.psidot = uniform() < 0.5 ? OMIP_R(0.0) : value(-20.0, 20.0);
        r.psi_r = uniform() < 0.8 ? OMIP_R(0.0) : value(-4.0, 4.0);
        for (k = 0; k < 3; ++k) {
            r.alpha_r[k] = uniform() < 0.8 ? OMIP_R(0.0) : value(-1.0, 1.0);
            r.beta_r[k] = uniform() < 0.8 ? OMIP_R(0.0) : value(-1.0, 1.0);
        }
        dt = uniform() < 0.7 ? OMIP_R(0.01) : value(0.0, 1.0);
        status = omip_control_step(&p, &s, &r, dt, &c);
        faults += (status & (OMIP_FAULT_NONFINITE | OMIP_FAULT_ENVELOPE | OMIP_FAULT_PARAMS)) != 0;

        /* what the documented ranges demand */
        params_valid = params_in_range(&p) && constants_finite(&p);
        fields[0] = &s.alpha;
        fields[1] = &s.alphadot;
        fields[2] = &s.beta;
        fields[3] = &s.betadot;
        fields[4] = &s.lhat_x;
        fields[5] = &s.lhat_y;
        fields[6] = &s.psi;
        fields[7] = &s.psidot;
        if (!params_valid) {
            want = OMIP_FAULT_PARAMS;
        } else {
            int finite = bits_finite(dt) && dt >= 0;
            for (k = 0; k < 8; ++k) {
                finite = finite && bits_finite(*fields[k]);
            }
            finite = finite && bits_finite(r.psi_r);
            for (k = 0; k < 3; ++k) {
                finite = finite && bits_finite(r.alpha_r[k]) && bits_finite(r.beta_r[k]);
            }
            if (!finite) {
                want = OMIP_FAULT_NONFINITE;
            } else if (fabs((double)s.alpha) > (double)p.angle_limit
                       || fabs((double)s.beta) > (double)p.angle_limit) {
                want = OMIP_FAULT_ENVELOPE;
            } else if (s.lhat_x < p.l_min || s.lhat_x > p.l_max || s.lhat_y < p.l_min
                       || s.lhat_y > p.l_max) {
                want = OMIP_FAULT_PROJECTED;
            } else {
                want = 0;
            }
        }
        if (want && !(status & want)) {
            if (violations < 10) {
                printf("call %ld: status %d lacks fault bit %d\n", call, status, want);
            }
            ++violations;
        }
        {
            const omip_real out[5] = {c.F_x, c.F_y, c.N_z, c.lhat_x, c.lhat_y};
            int bad = 0;
            for (k = 0; k < 5; ++k) {
                bad = bad || !bits_finite(out[k]);
            }
            for (k = 0; k < OMIP_N_WHEELS; ++k) {
                bad = bad || !bits_finite(c.F_w[k]);
            }
            for (k = 0; k < OMIP_N_WHEELS && params_valid && !bad; ++k) {
                bad = fabs((double)c.F_w[k]) > (double)p.force_max;
            }
            if (params_valid && !bad) { /* the estimates always leave projected */
                bad = c.lhat_x < p.l_min || c.lhat_x > p.l_max || c.lhat_y < p.l_min
                      || c.lhat_y > p.l_max;
            }
            if (bad) {
                if (violations < 10) {
                    printf("call %ld: status %d, command %g %g %g %g %g, F_w[0] %g "
                           "(force_max %g)\n", call, status, (double)out[0], (double)out[1],
                           (double)out[2], (double)out[3], (double)out[4], (double)c.F_w[0],
                           (double)p.force_max);
                }
                ++violations;
            }
        }
    }
    printf("fuzz: %ld calls, %ld violations, %ld faulted\n", n, violations, faults);
    return violations != 0;
}
