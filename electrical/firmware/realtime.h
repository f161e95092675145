/* The real-time part of the firmware: the tick interrupt (sample, then apply the queued duty),
 * the encoder interrupts (quadrature x4), the ADC interrupt (continuous conversions, moving
 * sums, over-current trip) and the bridge. Everything here runs in interrupts or is called with
 * interrupts disabled; main.c talks to it through these functions only. */
#ifndef RAPID_REALTIME_H
#define RAPID_REALTIME_H

#include <stdint.h>

#define DUTY_RING 64u /* duties queued ahead (power of two) */
/* Conversions per channel in one tick's reading: the last 8 of each, alternating, 1.73 ms before
 * the tick. Eight, not more: the window delays the current reading by half its length, which
 * the host records as part of the current filter (daq/backend_usb.cpp); a longer window
 * departs further from the first-order lag the identification corrects for. */
#define OVERSAMPLE 8u
#define ZERO_SAMPLES 64u
#define TICK_RECORDS 4u      /* ticks the main loop may fall behind before the run stops */
#define MAX_TRIP_COUNTS 170u /* 4.5 A at 185 mV/A, 5 V / 1024: the ACS712-05B's range */

/* One tick, as the tick interrupt saw it; main.c turns it into a TICK frame. */
typedef struct {
  uint32_t tick;
  int32_t encoder;
  uint16_t current_sum;
  uint16_t supply_sum;
  uint8_t samples;
  uint8_t level;
  uint8_t latency;
  uint8_t enc_errors;
  uint8_t flags;
} tick_record_t;

/* Pins and peripherals: bridge off first, then the timers and the ADC. */
void rt_init(void);

/* Tick period (Timer1 counts), mode (RW_MODE_*), in immediate mode how many ticks a duty may
 * come after its own (1 = before the next tick), the host-silence watchdog in ticks (and in ms,
 * for the stop report), the over-current trip in ADC counts from the zero. */
void rt_configure(uint16_t period, uint8_t mode, uint8_t late_ticks, uint16_t watchdog_ticks,
                  uint16_t watchdog_ms, uint16_t trip_counts);
/* Measures the current sensor with the bridge off: the sum of ZERO_SAMPLES conversions. */
uint16_t rt_measure_zero(void);
/* Clears the duty queue for a new run whose first tick is 0. */
void rt_prepare(void);
/* Bridge enabled at duty 0; the timers restart together; tick 0 comes one period later. */
void rt_run(void);
/* Bridge off, ticking stops; records `reason` unless a stop is already recorded. */
void rt_stop(uint8_t reason, uint16_t detail);
uint8_t rt_running(void);

/* Queues duties (signed PWM steps, -PWM_TOP-1 .. PWM_TOP+1) for ticks first .. first + n - 1.
 * Entries before the queue's end are duplicates and skipped. Returns 0, or RW_ERR_DUTY_GAP if
 * `first` lies after the queue's end (nothing queued from there on). */
uint8_t rt_queue_duties(uint32_t first, const int16_t* steps, uint8_t n);
/* The tick the next queued duty would be for (the queue's end). */
uint32_t rt_queue_end(void);

/* A valid host packet arrived: restart the host-silence watchdog. */
void rt_host_alive(void);

/* With interrupts off: a tick record or a stop is waiting for the main loop. */
uint8_t rt_has_work(void);
/* The oldest tick record not yet sent; returns 0 if there is none. */
uint8_t rt_next_record(tick_record_t* out);
/* A stop happened since the last call: fills tick, reason, detail and returns 1 (once). */
uint8_t rt_take_stop(uint32_t* tick, uint8_t* reason, uint16_t* detail);
uint8_t rt_encoder_errors(void);

#endif /* RAPID_REALTIME_H */
