#include "realtime.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "board.h"
#include "wire.h"

#define IN_MASK ((uint8_t)((1 << IN1_BIT) | (1 << IN2_BIT)))

/* Encoder: the ISR keeps a 16-bit count (and the last A/B state in GPIOR0, one-cycle access), the
 * tick ISR extends it to 32 bits; fewer registers to save keeps the edge ISR short. A tick sees
 * far fewer than 32768 counts (10 ms at 100 rad/s is 1600), so the 16-bit difference is exact. */
#define ENC_STATE GPIOR0
static volatile uint16_t enc_raw;
static uint16_t enc_last;
static int32_t enc_count;
static volatile uint8_t enc_errors;

/* ADC: moving sums of the last OVERSAMPLE conversions of each channel. */
static volatile uint16_t cur_sum, sup_sum;
static uint16_t cur_hist[OVERSAMPLE], sup_hist[OVERSAMPLE];
static uint8_t cur_i, sup_i;
static volatile uint8_t adc_on_supply, adc_filled;
static volatile uint8_t zeroing, zero_n;
static volatile uint16_t zero_acc;
static volatile uint16_t trip_zero, trip_counts;
static volatile uint8_t trip_armed, trip_strikes;

/* Duty queue: ring[head .. head + count) holds the duties for ticks head_tick, head_tick + 1, ...
 * head_tick is the first tick whose duty has not been applied. The tick ISR pops at the head,
 * rt_queue_duties (main loop, interrupts off) pushes at the end. In immediate mode head_tick may
 * fall behind tick_now: those ticks' duties are late, and each is applied when it arrives. */
static int16_t ring[DUTY_RING];
static volatile uint8_t ring_head, ring_count;
static volatile uint32_t head_tick;
static uint8_t late_ticks; /* immediate mode: how many ticks a duty may come after its own */

static volatile uint32_t tick_now;
static volatile uint8_t running;
static uint8_t mode;
static uint16_t watchdog_ticks, watchdog_detail;
static volatile uint16_t silent_ticks;

static tick_record_t records[TICK_RECORDS];
static volatile uint8_t rec_head, rec_count;

static volatile uint8_t stop_flag, stop_reason;
static volatile uint16_t stop_detail;
static volatile uint32_t stop_tick;

/* Quadrature x4: QUAD[previous << 2 | now], states (B << 1) | A; +1 when A leads B, 2 = both
 * lines changed (a skipped state: the direction is unknown, the count is not moved). */
static const int8_t QUAD[16] = {0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0};

static inline uint8_t encoder_lines(void) {
  return (ENC_PIN_REG >> ENC_A_BIT) & 3u;
}

static void bridge_off(void) {
  BRIDGE_PORT &= (uint8_t) ~(IN_MASK | (1 << STBY_BIT));
  OCR4A = 0;
}

/* Signed PWM steps: 0 = IN1 = IN2 = low (stop); n > 0: IN1, duty n/(PWM_TOP + 1). */
static inline void apply_steps(int16_t n) {
  const uint8_t rest = BRIDGE_PORT & (uint8_t)~IN_MASK;
  if (n == 0) {
    BRIDGE_PORT = rest;
    OCR4A = 0;
    return;
  }
  const uint8_t dir = n > 0 ? (1 << IN1_BIT) : (1 << IN2_BIT);
  const uint16_t magnitude = n > 0 ? (uint16_t)n : (uint16_t)-n;
  if ((BRIDGE_PORT & IN_MASK) != dir) BRIDGE_PORT = rest; /* never the old way at the new duty */
  OCR4A = magnitude - 1;
  BRIDGE_PORT = rest | dir;
}

/* Interrupts off. */
static void stop_now(uint8_t reason, uint16_t detail) {
  bridge_off();
  TIMSK1 &= (uint8_t) ~(1 << OCIE1A);
  trip_armed = 0;
  if (running && !stop_flag) {
    stop_flag = 1;
    stop_reason = reason;
    stop_detail = detail;
    stop_tick = tick_now;
  }
  running = 0;
}

ISR(INT4_vect) {
  const uint8_t now = encoder_lines();
  const int8_t step = QUAD[(uint8_t)(ENC_STATE << 2) | now];
  ENC_STATE = now;
  if (step == 2) {
    ++enc_errors;
  } else {
    enc_raw += step;
  }
}
ISR(INT5_vect, ISR_ALIASOF(INT4_vect));

ISR(ADC_vect) {
  const uint16_t v = ADC;
  if (adc_on_supply) {
    ADMUX = ADC_REFS | ADC_CURRENT_MUX;
    ADCSRA |= (1 << ADSC);
    adc_on_supply = 0;
    sup_sum += v - sup_hist[sup_i];
    sup_hist[sup_i] = v;
    sup_i = (sup_i + 1) & (OVERSAMPLE - 1);
    return;
  }
  ADMUX = ADC_REFS | ADC_SUPPLY_MUX;
  ADCSRA |= (1 << ADSC);
  adc_on_supply = 1;
  cur_sum += v - cur_hist[cur_i];
  cur_hist[cur_i] = v;
  cur_i = (cur_i + 1) & (OVERSAMPLE - 1);
  if (adc_filled < OVERSAMPLE) ++adc_filled;
  if (zeroing && zero_n < ZERO_SAMPLES) {
    zero_acc += v;
    ++zero_n;
  }
  if (trip_armed) {
    const uint16_t off = v > trip_zero ? v - trip_zero : trip_zero - v;
    if (off > trip_counts) {
      /* Two conversions in a row (212 us apart, through the 93 Hz filter): one noisy code is
       * not an over-current. */
      if (++trip_strikes >= 2) stop_now(RW_STOP_OVERCURRENT, off);
    } else {
      trip_strikes = 0;
    }
  }
}

/* The tick: sample (encoder latch, the ADC sums of the conversions before now), then apply
 * duty[k]. Its duty takes effect at the next PWM period boundary, which the synchronised timers
 * put one PWM period (31.25 us) after the tick (OCR4A is double-buffered in fast PWM mode). */
ISR(TIMER1_COMPA_vect) {
  const uint16_t latency = TCNT1;
  MARK_PIN = (1 << MARK_BIT); /* writing 1 to PINx toggles the pin */
  const uint16_t raw = enc_raw;
  enc_count += (int16_t)(raw - enc_last);
  enc_last = raw;
  tick_record_t r;
  r.encoder = enc_count;
  r.current_sum = cur_sum;
  r.supply_sum = sup_sum;
  r.samples = adc_filled;
  r.flags = 0;
  const uint32_t k = tick_now;
  if (++silent_ticks > watchdog_ticks) {
    stop_now(RW_STOP_HOST_SILENT, watchdog_detail);
    return;
  }
  if (ring_count != 0 && head_tick == k) {
    apply_steps(ring[ring_head]);
    ring_head = (ring_head + 1) & (DUTY_RING - 1);
    --ring_count;
    head_tick = k + 1;
  } else if (mode == RW_MODE_IMMEDIATE && k - head_tick < late_ticks) {
    r.flags |= RW_TICKF_HELD; /* the last duty applied holds until head_tick's comes */
  } else {
    stop_now(RW_STOP_UNDERRUN, (uint16_t)head_tick);
    return;
  }
  if (rec_count >= TICK_RECORDS) {
    stop_now(RW_STOP_TX_OVERFLOW, rec_count);
    return;
  }
  r.tick = k;
  r.level = ring_count;
  r.latency = latency > 255 ? 255 : (uint8_t)latency;
  r.enc_errors = enc_errors;
  records[(rec_head + rec_count) & (TICK_RECORDS - 1)] = r;
  ++rec_count;
  tick_now = k + 1;
}

void rt_init(void) {
  BRIDGE_PORT &= (uint8_t) ~((1 << PWM_BIT) | IN_MASK | (1 << STBY_BIT));
  BRIDGE_DDR |= (1 << PWM_BIT) | IN_MASK | (1 << STBY_BIT);
  MARK_DDR |= (1 << MARK_BIT);

  /* Timer4: fast PWM, TOP = ICR4 (mode 14), non-inverting on OC4A, no prescaler. */
  ICR4 = PWM_TOP;
  OCR4A = 0;
  TCCR4A = (1 << COM4A1) | (1 << WGM41);
  TCCR4B = (1 << WGM43) | (1 << WGM42) | (1 << CS40);

  /* Timer1: CTC (TOP = OCR1A), the tick clock; its interrupt is enabled by rt_run(). */
  TCCR1A = 0;
  TCCR1B = (1 << WGM12) | TICK_PRESCALE_BITS;
  OCR1A = 19999; /* 100 Hz until CONFIG */
  TIMSK1 = 0;

  /* Encoder lines with pull-ups, both edges of both lines. */
  ENC_DDR &= (uint8_t) ~((1 << ENC_A_BIT) | (1 << ENC_B_BIT));
  ENC_PORT |= (1 << ENC_A_BIT) | (1 << ENC_B_BIT);
  EICRB = (1 << ISC40) | (1 << ISC50);
  EIFR = (1 << INTF4) | (1 << INTF5);
  ENC_STATE = encoder_lines();
  EIMSK |= (1 << INT4) | (1 << INT5);

  /* ADC: conversions back to back from here on, alternating current and supply. */
  DIDR0 = (1 << ADC_CURRENT_MUX) | (1 << ADC_SUPPLY_MUX);
  ADCSRB = 0;
  ADMUX = ADC_REFS | ADC_CURRENT_MUX;
  adc_on_supply = 0;
  ADCSRA = (1 << ADEN) | (1 << ADIE) | (1 << ADSC) | ADC_PRESCALE_BITS;
}

void rt_configure(uint16_t period, uint8_t run_mode, uint8_t late, uint16_t watchdog,
                  uint16_t watchdog_ms, uint16_t trip) {
  const uint8_t sreg = SREG;
  cli();
  OCR1A = period - 1;
  mode = run_mode;
  late_ticks = late;
  watchdog_ticks = watchdog;
  watchdog_detail = watchdog_ms;
  trip_counts = trip;
  SREG = sreg;
}

uint16_t rt_measure_zero(void) {
  cli();
  zero_acc = 0;
  zero_n = 0;
  zeroing = 1;
  sei();
  while (zero_n < ZERO_SAMPLES) wdt_reset();
  cli();
  zeroing = 0;
  const uint16_t sum = zero_acc;
  trip_zero = (uint16_t)((sum + ZERO_SAMPLES / 2) / ZERO_SAMPLES);
  sei();
  return sum;
}

void rt_prepare(void) {
  cli();
  ring_head = 0;
  ring_count = 0;
  head_tick = 0;
  sei();
}

void rt_run(void) {
  cli();
  enc_last = enc_raw;
  enc_count = 0;
  enc_errors = 0;
  tick_now = 0;
  rec_head = 0;
  rec_count = 0;
  silent_ticks = 0;
  stop_flag = 0;
  trip_strikes = 0;
  /* Both counters from zero, the prescaler reset, then started two instructions apart: every
   * tick falls on a PWM period boundary. */
  TCCR1B &= (uint8_t) ~((1 << CS12) | (1 << CS11) | (1 << CS10));
  TCCR4B &= (uint8_t) ~((1 << CS42) | (1 << CS41) | (1 << CS40));
  TCNT1 = 0;
  TCNT4 = 0;
  OCR4A = 0;
  BRIDGE_PORT = (BRIDGE_PORT & (uint8_t)~IN_MASK) | (1 << STBY_BIT);
  TIFR1 = (1 << OCF1A);
  TIMSK1 = (1 << OCIE1A);
  running = 1;
  trip_armed = 1;
  GTCCR = (1 << PSRSYNC);
  TCCR4B |= (1 << CS40);
  TCCR1B |= TICK_PRESCALE_BITS;
  sei();
}

void rt_stop(uint8_t reason, uint16_t detail) {
  const uint8_t sreg = SREG;
  cli();
  stop_now(reason, detail);
  SREG = sreg;
}

uint8_t rt_running(void) {
  return running;
}

uint8_t rt_queue_duties(uint32_t first, const int16_t* steps, uint8_t n) {
  for (uint8_t i = 0; i < n; ++i) {
    const uint32_t t = first + i;
    cli();
    const uint32_t end = head_tick + ring_count;
    if (t < end) {
      sei();
      continue;
    }
    if (t > end) {
      sei();
      return RW_ERR_DUTY_GAP;
    }
    if (ring_count >= DUTY_RING) {
      sei();
      return 0; /* full: the host sends the rest when the TICK level says there is room */
    }
    if (t < tick_now) {
      /* Immediate mode, its tick has passed (so the queue is empty): applied on arrival. */
      apply_steps(steps[i]);
      head_tick = t + 1;
    } else {
      ring[(ring_head + ring_count) & (DUTY_RING - 1)] = steps[i];
      ++ring_count;
    }
    sei();
  }
  return 0;
}

uint32_t rt_queue_end(void) {
  cli();
  const uint32_t end = head_tick + ring_count;
  sei();
  return end;
}

void rt_host_alive(void) {
  cli();
  silent_ticks = 0;
  sei();
}

uint8_t rt_has_work(void) {
  return rec_count != 0 || stop_flag;
}

uint8_t rt_next_record(tick_record_t* out) {
  cli();
  if (rec_count == 0) {
    sei();
    return 0;
  }
  *out = records[rec_head];
  rec_head = (rec_head + 1) & (TICK_RECORDS - 1);
  --rec_count;
  sei();
  return 1;
}

uint8_t rt_take_stop(uint32_t* tick, uint8_t* reason, uint16_t* detail) {
  cli();
  if (!stop_flag) {
    sei();
    return 0;
  }
  *tick = stop_tick;
  *reason = stop_reason;
  *detail = stop_detail;
  stop_flag = 0;
  sei();
  return 1;
}

uint8_t rt_encoder_errors(void) {
  return enc_errors;
}
