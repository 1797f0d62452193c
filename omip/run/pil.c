/* omip processor-in-the-loop (omip/run/pil.py): the firmware against the virtual robot.
 *
 * Appended to CasADi's C of OMIP_STEP (q, duty, P, h) -> (q+, volts): the virtual robot
 * (omip.run.pil.plant_function) over h seconds at constant duty cycles, and the sensors'
 * voltages at q+ (the two potentiometers, the gyro). q is the 3-D state, the heading and its
 * rate, then each rim's travel [m]; OMIP_NQ entries, OMIP_NW wheels.
 *
 * Two processors, one loop. With OMIP_PIL_CHIP (linked with libsimavr): the firmware's ELF
 * file runs in simavr's ATmega328P, cycle by cycle; every OMIP slice of cycles the plant
 * advances over the slice at the duty cycles the chip's timers and direction pins give, and the
 * chip's inputs follow the plant: the ADC's millivolts, the encoders' quadrature pins (each edge
 * stepped apart). The firmware's UART bytes are collected; each period's first conversion's
 * cycle is recorded (the host's view of the firmware's timing). Without it (software in the
 * loop): the same firmware core (omip_fw.c, compiled here) is called at each period's start with
 * the same ADC model and counts, and its compare values act after `latency` seconds.
 *
 * omip_pil_run returns 0, or 1 (the ELF file could not be loaded), 2 (a CasADi evaluation
 * failed), 3 (the chip crashed or stopped), 4 (the plant's state is not finite), 5 (the rod
 * fell: a tilt beyond cfg[C_LIMIT], where the model ends); *done is the periods completed.
 * An encoder more than MAX_EDGES edges from its count after a slice is set there at once (a
 * real input that fast loses edges too).
 */
#define MAX_EDGES 64
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifdef OMIP_PIL_CHIP
#include <simavr/avr_adc.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <fcntl.h>
#include <stdio.h>
#include <unistd.h>
#else
#include "omip_fw.h"
#endif

/* cfg entries */
enum { C_FCPU, C_SLICE, C_RATE, C_VREF, C_RIM, C_LATENCY, C_FAULT, C_FAULT_T, C_IA, C_IB,
       C_LIMIT, C_N };
/* faults on the wire (cfg[C_FAULT]) from cfg[C_FAULT_T] seconds on */
enum { F_NONE, F_POT_OPEN, F_STUCK, F_GYRO_RAIL };

typedef struct {
    double q[OMIP_NQ], volts[3], duty[OMIP_NW];
    const double *P, *cfg, *noise;
    casadi_int iw[OMIP_SZ_IW];
    casadi_real w[OMIP_SZ_W];
    long period;
    int stuck;
    double held[3];
} plant_t;

static int advance(plant_t *pl, double h)
{
    const casadi_real *arg[OMIP_SZ_ARG];
    casadi_real *res[OMIP_SZ_RES];
    double next[OMIP_NQ];
    arg[0] = pl->q;
    arg[1] = pl->duty;
    arg[2] = pl->P;
    arg[3] = &h;
    res[0] = next;
    res[1] = pl->volts;
    if (OMIP_STEP(arg, res, pl->iw, pl->w, 0)) return 2;
    for (int i = 0; i < OMIP_NQ; ++i) {
        if (!isfinite(next[i])) return 4;
        pl->q[i] = next[i];
    }
    const double lim = pl->cfg[C_LIMIT];
    if (fabs(pl->q[(int)pl->cfg[C_IA]]) > lim || fabs(pl->q[(int)pl->cfg[C_IB]]) > lim) return 5;
    return 0;
}

/* the channel's voltage now: the plant's, its noise for this period, and the wire's fault */
static double channel_volts(plant_t *pl, int ch, double t)
{
    double v = pl->volts[ch] + pl->noise[3 * pl->period + ch];
    const int fault = (int)pl->cfg[C_FAULT];
    if (t >= pl->cfg[C_FAULT_T]) {
        if (fault == F_POT_OPEN && ch == 0) v = 0.0;
        if (fault == F_GYRO_RAIL && ch == 2) v = pl->cfg[C_VREF];
        if (fault == F_STUCK && ch == 0) {
            if (!pl->stuck) pl->held[0] = v;
            pl->stuck = 1;
            v = pl->held[0];
        }
    }
    return v;
}

/* the ADC's input in whole millivolts, as simavr takes it, within [0, vref] */
static uint32_t millivolts(double v, double vref)
{
    const double mv = floor(v * 1000.0 + 0.5);
    return (uint32_t)(mv < 0 ? 0 : (mv > vref * 1000.0 ? vref * 1000.0 : mv));
}

static long count_of(const plant_t *pl, int k)
{
    return (long)floor(pl->q[OMIP_NQ - OMIP_NW + k] / pl->cfg[C_RIM]);
}

#ifdef OMIP_PIL_CHIP

typedef struct {
    uint8_t *uart;
    long n_uart, cap_uart;
    double *starts;
    long n_starts, cap_starts;
    avr_t *avr;
} chip_t;

static void on_uart(struct avr_irq_t *irq, uint32_t value, void *param)
{
    chip_t *c = (chip_t *)param;
    (void)irq;
    if (c->n_uart < c->cap_uart) c->uart[c->n_uart++] = (uint8_t)value;
}

static void on_adc(struct avr_irq_t *irq, uint32_t value, void *param)
{
    chip_t *c = (chip_t *)param;
    union { avr_adc_mux_t mux; uint32_t v; } e;
    (void)irq;
    e.v = value;
    if (e.mux.kind == ADC_MUX_SINGLE && e.mux.src == 0 && c->n_starts < c->cap_starts)
        c->starts[c->n_starts++] = (double)c->avr->cycle;
}

/* the duty cycle the chip's timer k gives its motor: the compare value over 255 when the
 * timer runs in phase-correct PWM with its output enabled on an output pin, signed by the
 * direction pin (an output driven high: counter-clockwise positive) */
static double chip_duty(const avr_t *avr, int k)
{
    /* data-space addresses of the ATmega328P: OCR0A/B, OCR2A/B; TCCR0A/B, TCCR2A/B */
    static const uint16_t ocr[4] = {0x47, 0x48, 0xB3, 0xB4};
    static const uint16_t tcra[4] = {0x44, 0x44, 0xB0, 0xB0}, tcrb[4] = {0x45, 0x45, 0xB1, 0xB1};
    static const uint8_t com[4] = {0x80, 0x20, 0x80, 0x20};
    /* PWM pins PD6, PD5, PB3, PD3; direction pins PD7, PD4, PB0, PB4 (DDR, PORT) */
    static const uint16_t pwm_ddr[4] = {0x2A, 0x2A, 0x24, 0x2A};
    static const uint8_t pwm_bit[4] = {0x40, 0x20, 0x08, 0x08};
    static const uint16_t dir_ddr[4] = {0x2A, 0x2A, 0x24, 0x24}, dir_port[4] = {0x2B, 0x2B, 0x25, 0x25};
    static const uint8_t dir_bit[4] = {0x80, 0x10, 0x01, 0x10};
    const uint8_t a = avr->data[tcra[k]], b = avr->data[tcrb[k]];
    const int phase_correct = (a & 0x03) == 0x01 && !(b & 0x08);
    if (!phase_correct || !(a & com[k]) || !(b & 0x07) || !(avr->data[pwm_ddr[k]] & pwm_bit[k]))
        return 0.0;
    const double d = avr->data[ocr[k]] / 255.0;
    if (!(avr->data[dir_ddr[k]] & dir_bit[k])) return 0.0; /* a floating direction input */
    return (avr->data[dir_port[k]] & dir_bit[k]) ? d : -d;
}

/* encoder pins: motor k's channel A and B (port, bit) */
static const char enc_port[4][2] = {{'C', 'C'}, {'C', 'D'}, {'B', 'B'}, {'B', 'D'}};
static const int enc_bit[4][2] = {{3, 4}, {5, 2}, {1, 2}, {5, 0}};

static void set_encoder(avr_t *avr, int k, long count)
{
    static const uint8_t gray[4] = {0, 2, 3, 1}; /* A << 1 | B, A leading counting up */
    const uint8_t s = gray[((count % 4) + 4) % 4];
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(enc_port[k][0]), enc_bit[k][0]),
                  (s >> 1) & 1);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(enc_port[k][1]), enc_bit[k][1]),
                  s & 1);
}

static int run_until(avr_t *avr, avr_cycle_count_t until)
{
    while (avr->cycle < until) {
        const int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) return 3;
    }
    return 0;
}

int omip_pil_run(const char *elf, const double *P, const double *cfg, const double *q0,
                 const double *noise, long periods, double *trace, uint8_t *uart,
                 long *n_uart, double *starts, long *n_starts, long *done)
{
    elf_firmware_t fw;
    plant_t pl;
    chip_t c;
    long counts[OMIP_NW];
    memset(&fw, 0, sizeof fw);
    memset(&pl, 0, sizeof pl);
    /* simavr's loader prints what it loaded: keep it off the caller's stdout */
    fflush(stdout);
    const int saved = dup(1), null = open("/dev/null", O_WRONLY);
    if (saved >= 0 && null >= 0) dup2(null, 1);
    int bad = elf_read_firmware(elf, &fw) != 0;
    avr_t *avr = bad ? NULL : avr_make_mcu_by_name("atmega328p");
    if (avr) {
        avr_init(avr);
        avr->frequency = (uint32_t)cfg[C_FCPU];
        avr->vcc = avr->avcc = avr->aref = (uint32_t)(cfg[C_VREF] * 1000.0 + 0.5);
        avr->log = 0;
        avr_load_firmware(avr, &fw);
    }
    fflush(stdout);
    if (saved >= 0) {
        dup2(saved, 1);
        close(saved);
    }
    if (null >= 0) close(null);
    if (!avr) return 1;
    c.uart = uart; c.n_uart = 0; c.cap_uart = *n_uart;
    c.starts = starts; c.n_starts = 0; c.cap_starts = *n_starts;
    c.avr = avr;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart, &c);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                            on_adc, &c);
    pl.P = P; pl.cfg = cfg; pl.noise = noise;
    memcpy(pl.q, q0, sizeof pl.q);
    int err = advance(&pl, 0.0); /* the voltages at the start */
    const double fcpu = cfg[C_FCPU];
    const avr_cycle_count_t slice = (avr_cycle_count_t)cfg[C_SLICE];
    const avr_cycle_count_t per = (avr_cycle_count_t)(fcpu / cfg[C_RATE] + 0.5);
    for (int k = 0; k < OMIP_NW; ++k) {
        counts[k] = count_of(&pl, k);
        set_encoder(avr, k, counts[k]);
    }
    avr_cycle_count_t now = 0;
    *done = 0;
    for (long p = 0; p < periods && !err; ++p) {
        pl.period = p;
        double *row = trace + p * (OMIP_NQ + OMIP_NW);
        memcpy(row, pl.q, sizeof pl.q);
        for (int k = 0; k < OMIP_NW; ++k) row[OMIP_NQ + k] = chip_duty(avr, k);
        for (avr_cycle_count_t end = (avr_cycle_count_t)(p + 1) * per; now < end && !err;) {
            const double t = (double)now / fcpu;
            for (int ch = 0; ch < 3; ++ch)
                avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch),
                              millivolts(channel_volts(&pl, ch, t), cfg[C_VREF]));
            const avr_cycle_count_t until = now + slice < end ? now + slice : end;
            err = run_until(avr, until);
            if (err) break;
            for (int k = 0; k < OMIP_NW; ++k) pl.duty[k] = chip_duty(avr, k);
            err = advance(&pl, (double)(avr->cycle - now) / fcpu);
            now = avr->cycle;
            for (int k = 0; k < OMIP_NW && !err; ++k) {
                const long target = count_of(&pl, k);
                if (labs(target - counts[k]) > MAX_EDGES) counts[k] = target - 1;
                while (counts[k] != target && !err) { /* one edge at a time, 32 cycles apart */
                    counts[k] += target > counts[k] ? 1 : -1;
                    set_encoder(avr, k, counts[k]);
                    err = run_until(avr, avr->cycle + 32);
                }
            }
            now = avr->cycle;
        }
        if (!err) *done = p + 1;
    }
    *n_uart = c.n_uart;
    *n_starts = c.n_starts;
    avr_terminate(avr);
    return err;
}

#else /* software in the loop: the firmware's core on the host */

/* simavr's ADC: code = mV 1023 / vref_mV, rounded down, at most 1023 (the chip's model) */
static uint16_t code_of(uint32_t mv, double vref)
{
    const uint32_t ref = (uint32_t)(vref * 1000.0 + 0.5);
    const uint32_t code = mv * 1023u / ref;
    return (uint16_t)(code > 1023u ? 1023u : code);
}

int omip_sil_run(const double *P, const double *cfg, const double *q0, const double *noise,
                 long periods, double *trace, int16_t *frames, long *done)
{
    plant_t pl;
    omip_fw fw;
    omip_fw_inputs in;
    omip_fw_outputs out;
    double pending[OMIP_NW];
    memset(&pl, 0, sizeof pl);
    pl.P = P; pl.cfg = cfg; pl.noise = noise;
    memcpy(pl.q, q0, sizeof pl.q);
    int err = advance(&pl, 0.0);
    const double ts = 1.0 / cfg[C_RATE], latency = cfg[C_LATENCY], vref = cfg[C_VREF];
    *done = 0;
    for (long p = 0; p < periods && !err; ++p) {
        const double t = p * ts;
        pl.period = p;
        in.pot_alpha = code_of(millivolts(channel_volts(&pl, 0, t), vref), vref);
        in.pot_beta = code_of(millivolts(channel_volts(&pl, 1, t), vref), vref);
        in.gyro = code_of(millivolts(channel_volts(&pl, 2, t), vref), vref);
        for (int k = 0; k < OMIP_NW; ++k) in.count[k] = (int32_t)count_of(&pl, k);
        if (p == 0) omip_fw_init(&fw, &in);
        omip_fw_step(&fw, &in, &out);
        int16_t *f = frames + p * (4 + 2 * OMIP_NW);
        f[0] = (int16_t)out.status;
        f[1] = (int16_t)in.pot_alpha; f[2] = (int16_t)in.pot_beta; f[3] = (int16_t)in.gyro;
        for (int k = 0; k < OMIP_NW; ++k) {
            f[4 + k] = (int16_t)in.count[k];
            f[4 + OMIP_NW + k] = out.pwm[k];
            pending[k] = out.pwm[k] / (double)OMIP_FW_PWM_TOP;
        }
        double *row = trace + p * (OMIP_NQ + OMIP_NW);
        memcpy(row, pl.q, sizeof pl.q);
        for (int k = 0; k < OMIP_NW; ++k) row[OMIP_NQ + k] = pl.duty[k];
        /* the old duty cycles until the latency, then the new ones, in slices */
        const double slice = cfg[C_SLICE] / cfg[C_FCPU];
        for (double s = 0.0; s < ts - 1e-12 && !err;) {
            if (s < latency - 1e-12) {
                const double h = fmin(slice, latency - s);
                err = advance(&pl, h);
                s += h;
                continue;
            }
            for (int k = 0; k < OMIP_NW; ++k) pl.duty[k] = pending[k];
            const double h = fmin(slice, ts - s);
            err = advance(&pl, h);
            s += h;
        }
        if (!err) *done = p + 1;
    }
    return err;
}

/* The core over recorded inputs (a chip's telemetry): rows of pot_alpha, pot_beta, gyro and
 * each count, the first row omip_fw_init's; writes each later row's status and compare values,
 * and the measured state each step acted on (omip_fw_state's ten Q32 values a row). */
int omip_fw_replay(const int32_t *rows, long n_rows, int16_t *out_rows, int64_t *states)
{
    omip_fw fw;
    omip_fw_inputs in;
    omip_fw_outputs out;
    for (long r = 0; r < n_rows; ++r) {
        const int32_t *row = rows + r * (3 + OMIP_NW);
        in.pot_alpha = (uint16_t)row[0];
        in.pot_beta = (uint16_t)row[1];
        in.gyro = (uint16_t)row[2];
        for (int k = 0; k < OMIP_NW; ++k) in.count[k] = row[3 + k];
        int16_t *o = out_rows + r * (1 + OMIP_NW);
        if (r == 0) {
            omip_fw_init(&fw, &in);
            omip_fw_state(&fw, states);
            o[0] = (int16_t)fw.status;
            for (int k = 0; k < OMIP_NW; ++k) o[1 + k] = 0;
            continue;
        }
        omip_fw_step(&fw, &in, &out);
        omip_fw_state(&fw, states + 10 * r);
        o[0] = (int16_t)out.status;
        for (int k = 0; k < OMIP_NW; ++k) o[1 + k] = out.pwm[k];
    }
    return 0;
}

#endif
