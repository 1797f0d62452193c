/* The reference firmware for the ATmega328P at 16 MHz: the board around omip_fw.c.
 *
 * Timer1 in CTC mode ticks at OMIP_FW_RATE_HZ; the main loop sleeps (idle) between ticks,
 * then reads the three ADC channels and the encoders' counts, calls omip_fw_step, writes the
 * PWM compare values and direction pins, and sends one telemetry frame. Pin map (up to four
 * motors; docs/firmware_avr.rst):
 *
 *   ADC0 PC0  tilt potentiometer, alpha (x-z)     ADC1 PC1  tilt potentiometer, beta (y-z)
 *   ADC2 PC2  heading rate gyro                   TXD  PD1  telemetry, 1 Mbaud 8N1
 *   motor 1: PWM OC0A PD6, direction PD7, encoder A PC3, B PC4
 *   motor 2: PWM OC0B PD5, direction PD4, encoder A PC5, B PD2
 *   motor 3: PWM OC2A PB3, direction PB0, encoder A PB1, B PB2
 *   motor 4: PWM OC2B PD3, direction PB4, encoder A PB5, B PD0
 *
 * A direction pin high drives its wheel counter-clockwise positive (the wheel forces' sign);
 * an encoder counts up when its channel A leads B, which it must do moving that way.
 *
 * Telemetry frame, after the first sample (number 0, the inputs omip_fw_init read) and
 * then every period, little-endian (OMIP_FW_FRAME bytes): 0xA5, the frame's number (mod 256), the status (omip_fw.h), the step's cycles / 8 (2 bytes: omip_fw_step),
 * the period's work's cycles / 8 (2: from the wake-up to the PWM written), the codes of
 * ADC0-2 (2 each), each encoder's count mod 2^16 (2 each), each signed compare value (2
 * each), and the sum of the frame's bytes before it, mod 256.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "omip_fw.h"

#if OMIP_FW_N > 4
#error "the ATmega328P board drives at most four motors"
#endif
#if OMIP_BOARD_ADC_BITS != 10
#error "the ATmega328P's ADC has 10 bits: the robot file's [sensor] adc_bits must be 10"
#endif

/* Timer1's prescaler: the smallest that fits a period in 16 bits */
#if F_CPU / 8 / OMIP_FW_RATE_HZ <= 65536
#define T1_DIV 8
#define T1_CS _BV(CS11)
#elif F_CPU / 64 / OMIP_FW_RATE_HZ <= 65536
#define T1_DIV 64
#define T1_CS (_BV(CS11) | _BV(CS10))
#else
#error "OMIP_FW_RATE_HZ is too low for Timer1"
#endif
#define T1_TOP (F_CPU / T1_DIV / OMIP_FW_RATE_HZ - 1)

#ifndef OMIP_FW_SLOW_CYCLES
#define OMIP_FW_SLOW_CYCLES 0 /* tests: a slower period on purpose */
#endif
#define ADC_WAIT 2000u /* polls of a conversion (about 13 cycles each) before a timeout */

#define OMIP_FW_FRAME (14 + 4 * OMIP_FW_N)

static volatile uint8_t ticks;
static volatile int32_t counts[4];
static uint8_t quad[4];

ISR(TIMER1_COMPA_vect)
{
    ++ticks;
}

/* the four encoders' channels as 2-bit states (A << 1 | B) */
static uint8_t channel(uint8_t a, uint8_t b)
{
    return (uint8_t)((a ? 2 : 0) | (b ? 1 : 0));
}

static void encoders(void)
{
    /* +1 for 00 -> 10 -> 11 -> 01 -> 00 (A leads), -1 backwards, 0 for no or two steps */
    static const int8_t step[16] = {0, -1, 1, 0, 1, 0, 0, -1, -1, 0, 0, 1, 0, 1, -1, 0};
    const uint8_t b = PINB, c = PINC, d = PIND;
    const uint8_t now[4] = {channel(c & _BV(PC3), c & _BV(PC4)),
                            channel(c & _BV(PC5), d & _BV(PD2)),
                            channel(b & _BV(PB1), b & _BV(PB2)),
                            channel(b & _BV(PB5), d & _BV(PD0))};
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        counts[k] += step[(uint8_t)(quad[k] << 2) | now[k]];
        quad[k] = now[k];
    }
}

ISR(PCINT0_vect)
{
    encoders();
}

ISR(PCINT1_vect, ISR_ALIASOF(PCINT0_vect));
ISR(PCINT2_vect, ISR_ALIASOF(PCINT0_vect));

static void setup(void)
{
    /* direction pins and PWM outputs */
    DDRD |= _BV(PD7) | _BV(PD6) | _BV(PD5) | _BV(PD4) | _BV(PD3) | _BV(PD1);
    DDRB |= _BV(PB0) | _BV(PB3) | _BV(PB4);
    /* Timer0 and Timer2: phase-correct PWM, no prescaler (31.4 kHz), both outputs */
    TCCR0A = _BV(COM0A1) | _BV(COM0B1) | _BV(WGM00);
    TCCR0B = _BV(CS00);
    TCCR2A = _BV(COM2A1) | _BV(COM2B1) | _BV(WGM20);
    TCCR2B = _BV(CS20);
    OCR0A = OCR0B = OCR2A = OCR2B = 0;
    /* Timer1: CTC at the control rate */
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | T1_CS;
    OCR1A = T1_TOP;
    TIMSK1 = _BV(OCIE1A);
    /* ADC: AVcc reference, 125 kHz clock, ADC0-2 digital inputs off */
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    DIDR0 = _BV(ADC0D) | _BV(ADC1D) | _BV(ADC2D);
    /* encoders: pin-change interrupts on both channels of each */
    PCMSK0 = _BV(PCINT1) | _BV(PCINT2) | _BV(PCINT5);    /* PB1, PB2, PB5 */
    PCMSK1 = _BV(PCINT11) | _BV(PCINT12) | _BV(PCINT13); /* PC3, PC4, PC5 */
    PCMSK2 = _BV(PCINT16) | _BV(PCINT18);                /* PD0, PD2 */
    PCICR = _BV(PCIE0) | _BV(PCIE1) | _BV(PCIE2);
    encoders();
    for (uint8_t k = 0; k < 4; ++k) {
        counts[k] = 0;
    }
    /* telemetry: 1 Mbaud (U2X, UBRR 1 at 16 MHz: exact) */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(F_CPU / 8 / 1000000UL - 1);
    UCSR0B = _BV(TXEN0);
    UCSR0B = (uint8_t)_BV(TXEN0);
}

/* one conversion of ``ch``; sets *fault on a timeout */
static uint16_t convert(uint8_t ch, uint8_t *fault)
{
    ADMUX = (uint8_t)(_BV(REFS0) | ch);
    ADCSRA |= _BV(ADSC);
    for (uint16_t n = 0; n < ADC_WAIT; ++n) {
        if (!(ADCSRA & _BV(ADSC))) {
            return ADC;
        }
    }
    *fault |= OMIP_FW_ADC_TIMEOUT;
    return 0;
}

static void read_inputs(omip_fw_inputs *in, uint8_t *fault)
{
    in->pot_alpha = convert(0, fault);
    in->pot_beta = convert(1, fault);
    in->gyro = convert(2, fault);
    cli();
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        in->count[k] = counts[k];
    }
    sei();
}

static void drive(const int16_t pwm[OMIP_FW_N])
{
    volatile uint8_t *const ocr[4] = {&OCR0A, &OCR0B, &OCR2A, &OCR2B};
    volatile uint8_t *const port[4] = {&PORTD, &PORTD, &PORTB, &PORTB};
    const uint8_t pin[4] = {_BV(PD7), _BV(PD4), _BV(PB0), _BV(PB4)};
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        const int16_t c = pwm[k];
        *ocr[k] = (uint8_t)(c < 0 ? -c : c);
        if (c < 0) {
            *port[k] &= (uint8_t)~pin[k];
        } else {
            *port[k] |= pin[k];
        }
    }
}

static void put(uint8_t c, uint8_t *sum)
{
    loop_until_bit_is_set(UCSR0A, UDRE0);
    UDR0 = c;
    *sum = (uint8_t)(*sum + c);
}

static void put16(uint16_t v, uint8_t *sum)
{
    put((uint8_t)v, sum);
    put((uint8_t)(v >> 8), sum);
}

static void telemetry(uint8_t seq, const omip_fw_inputs *in, const omip_fw_outputs *out,
                      uint16_t step, uint16_t work)
{
    uint8_t sum = 0;
    put(0xA5, &sum);
    put(seq, &sum);
    put(out->status, &sum);
    put16(step, &sum);
    put16(work, &sum);
    put16(in->pot_alpha, &sum);
    put16(in->pot_beta, &sum);
    put16(in->gyro, &sum);
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        put16((uint16_t)in->count[k], &sum);
    }
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        put16((uint16_t)out->pwm[k], &sum);
    }
    put(sum, &sum);
}

static uint16_t since(uint16_t t0)
{
    const uint16_t t = TCNT1;
    return (uint16_t)(t >= t0 ? t - t0 : t + T1_TOP + 1 - t0);
}

int main(void)
{
    static omip_fw fw;
    omip_fw_inputs in;
    omip_fw_outputs out;
    uint8_t fault = 0, seq = 0, seen;
    setup();
    sei();
    read_inputs(&in, &fault);
    omip_fw_init(&fw, &in);
    omip_fw_fault(&fw, fault);
    for (uint8_t k = 0; k < OMIP_FW_N; ++k) {
        out.pwm[k] = 0;
    }
    out.status = fw.status;
    telemetry(seq++, &in, &out, 0, 0); /* frame 0: the first sample, what omip_fw_init read */
    seen = ticks;
    for (;;) {
        cli();
        while (ticks == seen) { /* sleep until the next tick (sei; sleep: no lost wake-up) */
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
            cli();
        }
        seen = ticks;
        sei();
        const uint16_t t0 = TCNT1;
        fault = 0;
        read_inputs(&in, &fault);
        omip_fw_fault(&fw, fault);
        const uint16_t t1 = TCNT1;
        omip_fw_step(&fw, &in, &out);
        const uint16_t step = since(t1);
#if OMIP_FW_SLOW_CYCLES > 0
        __builtin_avr_delay_cycles(OMIP_FW_SLOW_CYCLES);
#endif
        drive(out.pwm);
        const uint16_t work = since(t0);
        if (ticks != seen) { /* the next tick came before the period's work was done */
            omip_fw_fault(&fw, OMIP_FW_OVERRUN);
            const int16_t zero[4] = {0, 0, 0, 0};
            drive(zero);
            out.status |= OMIP_FW_OVERRUN;
        }
        telemetry(seq++, &in, &out, (uint16_t)(step * (T1_DIV / 8)),
                  (uint16_t)(work * (T1_DIV / 8)));
    }
}
