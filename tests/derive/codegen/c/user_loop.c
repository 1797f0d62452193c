/* A control loop written from omip.h alone, as a firmware developer new to the project
 * would (hand-written, not generated): the robot's defaults, one control step per period,
 * the estimates fed back, and the motors' duty cycles. */
#include <stdio.h>
#include "omip.h"

int main(void)
{
    omip_params params = OMIP_ROBOT_DEFAULTS;
    omip_state state = {0};
    omip_reference ref = OMIP_REFERENCE_UPRIGHT;
    omip_motion motion = {0};
    omip_command cmd;
    omip_real duty[OMIP_N_WHEELS];
    const omip_real dt = OMIP_R(0.01);
    int k, status = OMIP_OK;

    state.lhat_x = OMIP_R(0.5);
    state.lhat_y = OMIP_R(0.5);
    for (k = 0; k < 200; ++k) {
        /* stand-ins for the sensors: a tilt that decays */
        state.alpha = OMIP_R(0.1) * (OMIP_R(1.0) - (omip_real)k / OMIP_R(200.0));
        state.beta = OMIP_R(-0.05) * (OMIP_R(1.0) - (omip_real)k / OMIP_R(200.0));
        state.alphadot = OMIP_R(-0.05);
        state.betadot = OMIP_R(0.025);
        status = omip_control_step(&params, &state, &ref, dt, &cmd);
        if (status & ~(OMIP_FAULT_SATURATED | OMIP_FAULT_PROJECTED)) {
            printf("fault %d at step %d\n", status, k);
            return 1;
        }
        state.lhat_x = cmd.lhat_x;
        state.lhat_y = cmd.lhat_y;
        status = omip_motor_duty(&params, &motion, cmd.F_w, duty);
        if (status & ~OMIP_FAULT_SATURATED) {
            printf("motor fault %d at step %d\n", status, k);
            return 1;
        }
    }
    printf("%s %s, %d wheels: F_w[0] = %g N, duty[0] = %g\n", OMIP_ROBOT, OMIP_VERSION,
           OMIP_N_WHEELS, (double)cmd.F_w[0], (double)duty[0]);
    return 0;
}
