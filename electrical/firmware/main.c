/* rapid USB bench firmware: the protocol of PROTOCOL.md on UART0, the state machine
 * IDLE -> CONFIGURED -> STARTED -> RUNNING, and the main loop that turns tick records into TICK
 * frames. The real-time work (tick, encoder, ADC, bridge) is in realtime.c. */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "board.h"
#include "realtime.h"
#include "serial.h"
#include "wire.h"

#define FW_MAJOR 1
#define FW_MINOR 0
#define FW_PATCH 1

#define WATCHDOG_MIN_MS 20u
#define WATCHDOG_MAX_MS 5000u

static uint8_t state = RW_STATE_IDLE;
static uint16_t run_id;
static uint8_t rx_errors;   /* rejected host packets, mod 256 (in every TICK) */
static uint16_t crc_errors; /* packets with a bad CRC (ERROR detail) */
static uint16_t dropped_reported;

/* Appends the CRC, COBS-encodes, queues the frame and its delimiter. `pkt` needs 2 spare bytes. */
static void send_packet(uint8_t* pkt, uint8_t len) {
  const uint16_t crc = rw_crc16(pkt, len);
  rw_put_u16(pkt + len, crc);
  uint8_t out[RW_MAX_ENCODED + 1];
  const uint8_t n = (uint8_t)rw_cobs_encode(pkt, len + 2u, out);
  out[n] = 0;
  while (serial_tx_room() < n + 1u) wdt_reset(); /* drains at 50 kB/s */
  serial_write(out, n + 1u);
}

static void send_error(uint8_t seq, uint8_t code, uint16_t detail) {
  uint8_t p[1 + RW_ERROR_LEN + 2];
  p[0] = RW_ERROR;
  p[1 + RW_ERROR_SEQ] = seq;
  p[1 + RW_ERROR_CODE] = code;
  rw_put_u16(p + 1 + RW_ERROR_DETAIL, detail);
  send_packet(p, 1 + RW_ERROR_LEN);
}

static void reject(uint8_t seq, uint8_t code, uint16_t detail) {
  ++rx_errors;
  send_error(seq, code, detail);
}

static void send_ack(uint8_t seq, uint8_t type) {
  uint8_t p[1 + RW_ACK_LEN + 2];
  p[0] = RW_ACK;
  p[1 + RW_ACK_SEQ] = seq;
  p[1 + RW_ACK_TYPE] = type;
  send_packet(p, 1 + RW_ACK_LEN);
}

static void send_info(uint8_t seq) {
  uint8_t p[1 + RW_INFO_LEN + 2];
  uint8_t* q = p + 1;
  p[0] = RW_INFO;
  q[RW_INFO_SEQ] = seq;
  q[RW_INFO_PROTOCOL] = RW_PROTOCOL_VERSION;
  q[RW_INFO_FW_MAJOR] = FW_MAJOR;
  q[RW_INFO_FW_MINOR] = FW_MINOR;
  q[RW_INFO_FW_PATCH] = FW_PATCH;
  q[RW_INFO_MCU] = RW_MCU_ATMEGA2560;
  rw_put_u16(q + RW_INFO_BOARD_ID, eeprom_read_word((const uint16_t*)0));
  rw_put_u32(q + RW_INFO_F_CPU, F_CPU);
  rw_put_u32(q + RW_INFO_TICK_CLOCK_HZ, TICK_CLOCK_HZ);
  rw_put_u16(q + RW_INFO_MIN_PERIOD, TICK_MIN_PERIOD);
  rw_put_u16(q + RW_INFO_MAX_PERIOD, TICK_MAX_PERIOD);
  rw_put_u16(q + RW_INFO_ADC_REF_MV, ADC_REF_MV);
  q[RW_INFO_ADC_REF_KIND] = RW_ADC_REF_AVCC;
  q[RW_INFO_ADC_BITS] = 10;
  q[RW_INFO_OVERSAMPLE] = OVERSAMPLE;
  rw_put_u32(q + RW_INFO_ADC_CLOCK_HZ, ADC_CLOCK_HZ);
  rw_put_u16(q + RW_INFO_PWM_TOP, PWM_TOP);
  q[RW_INFO_RING] = DUTY_RING;
  rw_put_u16(q + RW_INFO_MAX_TRIP, MAX_TRIP_COUNTS);
  send_packet(p, 1 + RW_INFO_LEN);
}

static void send_tick(const tick_record_t* r) {
  uint8_t p[1 + RW_TICK_LEN + 2];
  uint8_t* q = p + 1;
  p[0] = RW_TICK;
  rw_put_u16(q + RW_TICK_RUN_ID, run_id);
  rw_put_u32(q + RW_TICK_TICK, r->tick);
  rw_put_u32(q + RW_TICK_ENCODER, (uint32_t)r->encoder);
  rw_put_u16(q + RW_TICK_CURRENT, r->current_sum);
  rw_put_u16(q + RW_TICK_SUPPLY, r->supply_sum);
  q[RW_TICK_SAMPLES] = r->samples;
  q[RW_TICK_LEVEL] = r->level;
  q[RW_TICK_LATENCY] = r->latency;
  q[RW_TICK_RX_ERRORS] = rx_errors;
  q[RW_TICK_ENC_ERRORS] = r->enc_errors;
  q[RW_TICK_FLAGS] = r->flags;
  send_packet(p, 1 + RW_TICK_LEN);
}

static void send_stopped(uint32_t tick, uint8_t reason, uint16_t detail) {
  uint8_t p[1 + RW_STOPPED_LEN + 2];
  uint8_t* q = p + 1;
  p[0] = RW_STOPPED;
  rw_put_u16(q + RW_STOPPED_RUN_ID, run_id);
  rw_put_u32(q + RW_STOPPED_TICK, tick);
  q[RW_STOPPED_REASON] = reason;
  rw_put_u16(q + RW_STOPPED_DETAIL, detail);
  send_packet(p, 1 + RW_STOPPED_LEN);
}

/* A stop the real-time part recorded (any reason) goes out once; the run is over. */
static void report_stop(void) {
  uint32_t tick;
  uint8_t reason;
  uint16_t detail;
  if (rt_take_stop(&tick, &reason, &detail)) {
    send_stopped(tick, reason, detail);
    if (state == RW_STATE_RUNNING) state = RW_STATE_CONFIGURED;
  }
}

static void on_config(const uint8_t* q, uint8_t len) {
  const uint8_t seq = q[RW_CONFIG_SEQ];
  if (len != RW_CONFIG_LEN) return reject(seq, RW_ERR_LENGTH, len);
  if (state == RW_STATE_RUNNING) return reject(seq, RW_ERR_STATE, state);
  const uint16_t period = rw_get_u16(q + RW_CONFIG_PERIOD);
  const uint8_t mode = q[RW_CONFIG_MODE];
  const uint16_t watchdog_ms = rw_get_u16(q + RW_CONFIG_WATCHDOG_MS);
  uint16_t trip = rw_get_u16(q + RW_CONFIG_TRIP);
  if (period < TICK_MIN_PERIOD) return reject(seq, RW_ERR_VALUE, RW_CONFIG_PERIOD);
  if (mode != RW_MODE_LOOKAHEAD && mode != RW_MODE_IMMEDIATE) {
    return reject(seq, RW_ERR_VALUE, RW_CONFIG_MODE);
  }
  if (watchdog_ms < WATCHDOG_MIN_MS || watchdog_ms > WATCHDOG_MAX_MS) {
    return reject(seq, RW_ERR_VALUE, RW_CONFIG_WATCHDOG_MS);
  }
  if (trip > MAX_TRIP_COUNTS) return reject(seq, RW_ERR_VALUE, RW_CONFIG_TRIP);
  const uint8_t late = q[RW_CONFIG_LATE];
  if (late == 0) return reject(seq, RW_ERR_VALUE, RW_CONFIG_LATE);
  if (trip == 0) trip = MAX_TRIP_COUNTS;
  /* Whole ticks, rounded up, at least one. */
  const uint32_t ticks = ((uint32_t)watchdog_ms * (TICK_CLOCK_HZ / 1000u) + period - 1u) / period;
  rt_configure(period, mode, late, ticks < 1 ? 1 : (uint16_t)ticks, watchdog_ms, trip);
  state = RW_STATE_CONFIGURED;
  send_ack(seq, RW_CONFIG);
}

static void on_start(const uint8_t* q, uint8_t len) {
  const uint8_t seq = q[RW_START_SEQ];
  if (len != RW_START_LEN) return reject(seq, RW_ERR_LENGTH, len);
  if (state != RW_STATE_CONFIGURED && state != RW_STATE_STARTED) {
    return reject(seq, RW_ERR_STATE, state);
  }
  const uint16_t zero = rt_measure_zero(); /* ~14 ms, the bridge is off */
  rt_prepare();
  run_id = rw_get_u16(q + RW_START_RUN_ID);
  state = RW_STATE_STARTED;
  uint8_t p[1 + RW_ACK_START_LEN + 2];
  p[0] = RW_ACK;
  p[1 + RW_ACK_SEQ] = seq;
  p[1 + RW_ACK_TYPE] = RW_START;
  rw_put_u16(p + 1 + RW_ACK_ZERO_SUM, zero);
  p[1 + RW_ACK_ZERO_N] = ZERO_SAMPLES;
  send_packet(p, 1 + RW_ACK_START_LEN);
}

static void on_run(const uint8_t* q, uint8_t len) {
  const uint8_t seq = q[RW_START_SEQ];
  if (len != RW_START_LEN) return reject(seq, RW_ERR_LENGTH, len);
  if (state != RW_STATE_STARTED) return reject(seq, RW_ERR_STATE, state);
  if (rw_get_u16(q + RW_START_RUN_ID) != run_id) return reject(seq, RW_ERR_RUN_ID, run_id);
  rt_run();
  state = RW_STATE_RUNNING;
  send_ack(seq, RW_RUN);
}

static void on_duties(const uint8_t* q, uint8_t len) {
  const uint8_t seq = q[RW_DUTIES_SEQ];
  if (len < RW_DUTIES_DATA) return reject(seq, RW_ERR_LENGTH, len);
  const uint8_t n = q[RW_DUTIES_N];
  if (n > RW_MAX_DUTIES || len != RW_DUTIES_DATA + 2u * n) return reject(seq, RW_ERR_LENGTH, len);
  if (state != RW_STATE_STARTED && state != RW_STATE_RUNNING) {
    return reject(seq, RW_ERR_STATE, state);
  }
  if (rw_get_u16(q + RW_DUTIES_RUN_ID) != run_id) return reject(seq, RW_ERR_RUN_ID, run_id);
  int16_t steps[RW_MAX_DUTIES];
  for (uint8_t i = 0; i < n; ++i) {
    const int16_t d = (int16_t)rw_get_u16(q + RW_DUTIES_DATA + 2u * i);
    if (d < -RW_DUTY_FULL) return reject(seq, RW_ERR_VALUE, RW_DUTIES_DATA + 2u * i);
    const uint16_t magnitude = d < 0 ? (uint16_t)-d : (uint16_t)d;
    /* round(|d| * (PWM_TOP + 1) / RW_DUTY_FULL): duty n/500 is OCR4A = n - 1 */
    const int16_t s =
        (int16_t)(((uint32_t)magnitude * (PWM_TOP + 1u) + RW_DUTY_FULL / 2) / RW_DUTY_FULL);
    steps[i] = d < 0 ? -s : s;
  }
  if (rt_queue_duties(rw_get_u32(q + RW_DUTIES_FIRST), steps, n) == RW_ERR_DUTY_GAP) {
    send_error(seq, RW_ERR_DUTY_GAP, (uint16_t)rt_queue_end());
  }
}

static void on_stop(const uint8_t* q, uint8_t len) {
  const uint8_t seq = q[RW_STOP_SEQ];
  if (len != RW_STOP_LEN) return reject(seq, RW_ERR_LENGTH, len);
  rt_stop(RW_STOP_HOST, 0);
  report_stop();
  if (state != RW_STATE_IDLE) state = RW_STATE_CONFIGURED;
  send_ack(seq, RW_STOP);
}

static void on_packet(const uint8_t* pkt, uint8_t n) {
  const uint8_t type = pkt[0];
  const uint8_t* q = pkt + 1;
  const uint8_t len = n - 1;
  const uint8_t seq = len > 0 ? q[0] : 0;
  if (len == 0) return reject(0, RW_ERR_LENGTH, len);
  rt_host_alive();
  switch (type) {
    case RW_HELLO:
      if (len != RW_HELLO_LEN) return reject(seq, RW_ERR_LENGTH, len);
      if (q[RW_HELLO_VERSION] != RW_PROTOCOL_VERSION) {
        send_error(seq, RW_ERR_VERSION, RW_PROTOCOL_VERSION);
      }
      send_info(seq);
      return;
    case RW_CONFIG:
      return on_config(q, len);
    case RW_START:
      return on_start(q, len);
    case RW_RUN:
      return on_run(q, len);
    case RW_DUTIES:
      return on_duties(q, len);
    case RW_STOP:
      return on_stop(q, len);
    default:
      return reject(seq, RW_ERR_TYPE, type);
  }
}

/* COBS frame assembly: bytes up to a 0x00 delimiter are one frame. */
static uint8_t frame[RW_MAX_ENCODED];
static uint8_t frame_len, frame_overrun;

/* Returns 1 when a frame ended (handled or rejected). */
static uint8_t feed(uint8_t b) {
  if (b != 0) {
    if (frame_len < sizeof frame) {
      frame[frame_len++] = b;
    } else {
      frame_overrun = 1;
    }
    return 0;
  }
  if (frame_len == 0 && !frame_overrun) return 0; /* idle delimiters */
  uint8_t pkt[RW_MAX_PACKET];
  const uint8_t n = frame_overrun ? 0 : (uint8_t)rw_cobs_decode(frame, frame_len, pkt, sizeof pkt);
  const uint8_t got = frame_len;
  frame_len = 0;
  frame_overrun = 0;
  if (n < 3) {
    reject(0, RW_ERR_LENGTH, got);
    return 1;
  }
  if (rw_crc16(pkt, n - 2u) != rw_get_u16(pkt + n - 2)) {
    if (crc_errors != 0xFFFF) ++crc_errors;
    reject(0, RW_ERR_CRC, crc_errors);
    return 1;
  }
  on_packet(pkt, n - 2u);
  return 1;
}

int main(void) {
  const uint8_t cause = MCUSR;
  MCUSR = 0;
  wdt_disable();
  rt_init(); /* bridge off before anything else */
  serial_init();
  /* A hung main loop resets the MCU (and with it the bridge, via the STBY pull-down). */
  wdt_enable(WDTO_120MS);
  set_sleep_mode(SLEEP_MODE_IDLE);
  sei();
  {
    /* A reset can cut short the frame that was leaving (a watchdog is not timed to the frames):
       a delimiter first ends that fragment, which the host drops as one bad frame, so BOOT is
       not read as its tail and lost with it (PROTOCOL.md, "Framing"). */
    static const uint8_t delimiter = 0;
    serial_write(&delimiter, 1);
    uint8_t p[1 + RW_BOOT_LEN + 2];
    p[0] = RW_BOOT;
    p[1 + RW_BOOT_PROTOCOL] = RW_PROTOCOL_VERSION;
    p[1 + RW_BOOT_CAUSE] = cause;
    send_packet(p, 1 + RW_BOOT_LEN);
  }
  for (;;) {
    wdt_reset();
    tick_record_t r;
    while (serial_tx_room() > RW_MAX_ENCODED && rt_next_record(&r)) send_tick(&r);
    report_stop();
    uint8_t b;
    while (serial_read(&b)) {
      if (feed(b)) break; /* one packet per pass: ticks go out first */
    }
    const uint16_t dropped = serial_rx_dropped();
    if (dropped != dropped_reported) {
      dropped_reported = dropped;
      ++rx_errors;
      send_error(0, RW_ERR_OVERFLOW, dropped);
    }
    cli();
    if (!serial_rx_pending() && !rt_has_work()) {
      sleep_enable();
      sei(); /* the instruction after SEI runs before any interrupt: no lost wake-up */
      sleep_cpu();
      sleep_disable();
    }
    sei();
  }
}
