/* The reference firmware's portable core: sensor codes in, PWM compare values out.
 *
 * Not generated: it reads the robot's numbers from the generated omip_board.h and calls the
 * generated controller (omip_fixed.h's omip_q_*_period, or omip.h's omip_period with
 * OMIP_FW_FLOAT). Plain C99 with integers only in the fixed-point build, so the host (software
 * in the loop, tests) and the microcontroller (main.c) compute the same bits from the same
 * codes. One call a period:
 *
 *     omip_fw fw;                          once, with the first sample:
 *     omip_fw_init(&fw, &in);
 *     every period:  status = omip_fw_step(&fw, &in, &out);  then write out.pwm[] to the timers
 *
 * What it does with the inputs (docs/firmware_avr.rst has the derivations and the costs):
 *   - the tilts by Eq. 46 from the potentiometers' codes (omip_board.h's exact integers);
 *   - their rates by the virtual experiment's filtered backward difference;
 *   - the heading rate from the gyro's code, the heading by its integral (wrapped to +-pi);
 *   - the platform's displacement from the encoders' counts (the wheel layout's least
 *     squares), turned into the world frame at the heading, summed into the position, and
 *     its velocity as the last period's displacement over the period, unfiltered (the duty
 *     cycles' back-EMF term needs it without a filter's lag: docs/firmware_avr.rst);
 *   - the controller (OMIP_FW_LAW: OMIP_LAW_LQR by default, OMIP_LAW_OUTER, or
 *     OMIP_LAW_ADAPTIVE), upright at the origin with the heading held at 0;
 *   - the duty cycles as signed compare values in [-OMIP_FW_PWM_TOP, OMIP_FW_PWM_TOP].
 *
 * Faults latch: once a bit of OMIP_FW_FAULTS is set, every later period commands zero (the
 * motors stopped) until omip_fw_init; the host reads the status over the telemetry. */
#ifndef OMIP_FW_H
#define OMIP_FW_H

#include <stdint.h>

#include "omip_board.h"
#include "omip.h"
#ifndef OMIP_FW_FLOAT
#include "omip_fixed.h"
#endif

#ifndef OMIP_FW_LAW
#define OMIP_FW_LAW OMIP_LAW_LQR
#endif

#ifndef OMIP_FW_RATE_HZ
#define OMIP_FW_RATE_HZ OMIP_BOARD_RATE_HZ /* the control rate [Hz]; make RATE_HZ=... */
#endif

#ifndef OMIP_FW_PWM_TOP
#define OMIP_FW_PWM_TOP 255 /* an 8-bit timer's phase-correct PWM: duty = compare / TOP */
#endif

#define OMIP_FW_N OMIP_BOARD_N_WHEELS
#define OMIP_FW_ADC_TOP ((1 << OMIP_BOARD_ADC_BITS) - 1)

/* Status bits (omip_fw_step's return and the telemetry's status byte). */
#define OMIP_FW_ENVELOPE 1     /* the controller's guard: an input beyond its range (a fall) */
#define OMIP_FW_POT_RAIL 2     /* a potentiometer's code at 0 or the top: disconnected */
#define OMIP_FW_GYRO_RAIL 4    /* the gyro's code at 0 or the top: saturated */
#define OMIP_FW_CONTROLLER 8   /* any other controller fault (non-finite, parameters, NULL) */
#define OMIP_FW_OVERRUN 16     /* main.c: a period's work outlasted the period */
#define OMIP_FW_ADC_TIMEOUT 32 /* main.c: a conversion did not complete */
#define OMIP_FW_ADC_STUCK 64   /* a potentiometer's code unchanged for OMIP_FW_STUCK_PERIODS */
#define OMIP_FW_FAULTS 127     /* every bit above latches and stops the motors */
#define OMIP_FW_SATURATED 128  /* not a fault: a wheel force or a duty cycle was limited */

#ifndef OMIP_FW_STUCK_PERIODS
/* half a second: a balancing rod's reading, and its noise, move by a code far more often */
#define OMIP_FW_STUCK_PERIODS (OMIP_FW_RATE_HZ / 2)
#endif

/* Inputs: the channels' codes and each encoder's count (free running, wrapping). */
typedef struct {
    uint16_t pot_alpha, pot_beta, gyro;
    int32_t count[OMIP_FW_N];
} omip_fw_inputs;

/* Outputs: signed compare values (the sign is the direction pin), the status. */
typedef struct {
    int16_t pwm[OMIP_FW_N];
    uint8_t status;
} omip_fw_outputs;

/* The core's state between periods (fill with omip_fw_init only). */
typedef struct {
    int32_t alpha, beta;          /* the last tilts, Q32 rad >> 2 (Q30) */
    int32_t alphadot, betadot;    /* filtered rates, Q24 rad/s */
    int64_t psi;                  /* heading, Q32 rad, in [-pi, pi) */
    int32_t psidot;               /* heading rate, Q24 rad/s */
    int64_t x, y;                 /* position from the start, world frame, Q32 m */
    int32_t xdot, ydot;           /* velocity over the last period, Q24 m/s */
    int32_t count[OMIP_FW_N];     /* the last counts */
    int32_t lhat_x, lhat_y;       /* OMIP_LAW_ADAPTIVE's estimates, Q of omip_fixed.h */
    int32_t ref[4];               /* OMIP_LAW_OUTER's filter: ref_x, refdot_x, ref_y, refdot_y */
    uint16_t code[2];             /* the potentiometers' last codes */
    uint16_t same[2];             /* periods each has not changed */
    uint8_t status;               /* the latched faults */
} omip_fw;

void omip_fw_init(omip_fw *fw, const omip_fw_inputs *in);

/* One period; returns the status (latched faults, and OMIP_FW_SATURATED for this period). */
uint8_t omip_fw_step(omip_fw *fw, const omip_fw_inputs *in, omip_fw_outputs *out);

/* Latch a fault found outside the core (OMIP_FW_OVERRUN, OMIP_FW_ADC_TIMEOUT). */
void omip_fw_fault(omip_fw *fw, uint8_t bits);

/* The measured state, Q32 each: alpha, alphadot, beta, betadot, psi, psidot, x, y, xdot,
 * ydot (host tools; the firmware does not call it). */
void omip_fw_state(const omip_fw *fw, int64_t out[10]);

#endif /* OMIP_FW_H */
