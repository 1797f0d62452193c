/* Batch wrappers over the generated C library for tests/derive/codegen/test_equivalence.py: each evaluates
 * one function on n rows of packed inputs (the ports' order) into n rows of outputs. */
#include "omip.h"
#include "omip_model.h"

void b_planar_dynamics(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 9 * i;
        omip_planar_dynamics(r, r + 2, r[4], r + 5, out + 2 * i);
    }
}

void b_planar_dynamics_full(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 12 * i;
        omip_planar_dynamics_full(r, r + 2, r[4], r + 5, out + 2 * i);
    }
}

void b_omip_dynamics(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 17 * i;
        omip_dynamics(r, r + 4, r + 8, r + 10, out + 4 * i);
    }
}

void b_wheel_forces(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        omip_wheel_forces(in + 4 * i, in[4 * i + 3], out + OMIP_N_WHEELS * i);
    }
}

void b_platform_force(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + (OMIP_N_WHEELS + 1) * i;
        omip_platform_force(r, r[OMIP_N_WHEELS], out + 3 * i);
    }
}

void b_platform_motion(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 5 * i;
        omip_platform_motion(r, r[3], r[4], out + 3 * i, out + 3 * i + 2);
    }
}

void b_world_to_body(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        omip_world_to_body(in + 3 * i, in[3 * i + 2], out + 2 * i);
    }
}

void b_yaw_control(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 6 * i;
        out[i] = omip_yaw_control(r, r[2], r + 3);
    }
}

void b_backstepping(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 12 * i;
        omip_backstepping(r, r + 3, r + 6, out + 4 * i);
    }
}

void b_closed_loop_planar(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        const double *r = in + 15 * i;
        omip_closed_loop_planar(r, r + 5, r + 8, out + 8 * i, out + 8 * i + 5);
    }
}

void b_sensor_angle(long n, const double *in, double *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        out[i] = omip_sensor_angle(in[3 * i], in[3 * i + 1], in[3 * i + 2]);
    }
}
