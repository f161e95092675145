/* The wire format of the rapid USB bench, protocol version 1 (PROTOCOL.md in this folder).
 *
 * One definition of every byte, shared by the firmware (C11, avr-gcc) and the host
 * (daq/usb_protocol.cpp, C++20): message types, payload offsets, error and stop codes, the
 * CRC and the COBS framing. Plain C that compiles unchanged as C++ (no casts, no packed
 * structs: fields are read and written byte by byte, little-endian, at the offsets below).
 *
 * A packet is  type (1 byte) | payload | CRC-16 (2 bytes, little-endian)  where the CRC is
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor; check value
 * 0x29B1 for "123456789") over type and payload. On the wire each packet is COBS-encoded and
 * followed by one 0x00 delimiter, so a receiver resynchronises at the next 0x00 after a lost or
 * corrupted byte. */
#ifndef RAPID_WIRE_H
#define RAPID_WIRE_H

#include <stddef.h>
#include <stdint.h>

#define RW_PROTOCOL_VERSION 1
#define RW_BAUD 500000UL   /* 8N1; 16 MHz / (8 * (3 + 1)) with U2X: exact */
#define RW_MAX_PACKET 64   /* type + payload + CRC, decoded */
#define RW_MAX_ENCODED 66  /* COBS of RW_MAX_PACKET bytes: + 1 overhead byte (< 254) */
#define RW_MAX_DUTIES 16   /* duties in one DUTIES packet */
#define RW_DUTY_FULL 32767 /* duty 1.0 as int16; -32767 .. 32767 */
#define RW_MCU_ATMEGA2560 1

/* Packet types. Host -> device below 0x80, device -> host from 0x80. */
enum {
  RW_HELLO = 0x01,  /* seq, host_version                        -> INFO or ERROR(VERSION) */
  RW_CONFIG = 0x02, /* seq, period, mode, watchdog_ms, trip     -> ACK or ERROR */
  RW_START = 0x03,  /* seq, run_id: bridge off, zero the current -> ACK(zero) */
  RW_RUN = 0x04,    /* seq, run_id: tick 0 one period later      -> ACK */
  RW_DUTIES = 0x05, /* seq, run_id, first_tick, n, duty[n]       (no reply; TICK has the level) */
  RW_STOP = 0x06,   /* seq: bridge off                           -> [STOPPED,] ACK */
  RW_INFO = 0x81,
  RW_ACK = 0x82,
  RW_ERROR = 0x83,
  RW_TICK = 0x84,
  RW_STOPPED = 0x85,
  RW_BOOT = 0x86
};

/* Payload offsets (bytes after the type byte) and payload lengths. */
enum {
  /* HELLO */
  RW_HELLO_SEQ = 0,
  RW_HELLO_VERSION = 1,
  RW_HELLO_LEN = 2,
  /* CONFIG: period in ticks of the tick clock (INFO tick_clock_hz); mode RW_MODE_*;
   * watchdog_ms: stop after this long without a valid packet while running; trip: over-current
   * threshold in ADC counts from the zero for one conversion (0 = the firmware's maximum);
   * late: immediate mode, how many ticks a duty may arrive after its own tick (1 = before the
   * next tick; lookahead mode ignores it). */
  RW_CONFIG_SEQ = 0,
  RW_CONFIG_PERIOD = 1,
  RW_CONFIG_MODE = 3,
  RW_CONFIG_WATCHDOG_MS = 4,
  RW_CONFIG_TRIP = 6,
  RW_CONFIG_LATE = 8,
  RW_CONFIG_LEN = 9,
  /* START, RUN */
  RW_START_SEQ = 0,
  RW_START_RUN_ID = 1,
  RW_START_LEN = 3,
  /* DUTIES: duty[i] applies at tick first_tick + i */
  RW_DUTIES_SEQ = 0,
  RW_DUTIES_RUN_ID = 1,
  RW_DUTIES_FIRST = 3,
  RW_DUTIES_N = 7,
  RW_DUTIES_DATA = 8, /* int16 each */
  /* STOP */
  RW_STOP_SEQ = 0,
  RW_STOP_LEN = 1,
  /* INFO */
  RW_INFO_SEQ = 0,
  RW_INFO_PROTOCOL = 1,
  RW_INFO_FW_MAJOR = 2,
  RW_INFO_FW_MINOR = 3,
  RW_INFO_FW_PATCH = 4,
  RW_INFO_MCU = 5,
  RW_INFO_BOARD_ID = 6,
  RW_INFO_F_CPU = 8,
  RW_INFO_TICK_CLOCK_HZ = 12,
  RW_INFO_MIN_PERIOD = 16,
  RW_INFO_MAX_PERIOD = 18,
  RW_INFO_ADC_REF_MV = 20,
  RW_INFO_ADC_REF_KIND = 22,
  RW_INFO_ADC_BITS = 23,
  RW_INFO_OVERSAMPLE = 24,
  RW_INFO_ADC_CLOCK_HZ = 25,
  RW_INFO_PWM_TOP = 29,
  RW_INFO_RING = 31,
  RW_INFO_MAX_TRIP = 32,
  RW_INFO_LEN = 34,
  /* ACK: seq and type of the packet acknowledged, then per type: START -> zero_sum u16,
   * zero_n u8 (sum of zero_n current conversions with the bridge off) */
  RW_ACK_SEQ = 0,
  RW_ACK_TYPE = 1,
  RW_ACK_LEN = 2,
  RW_ACK_ZERO_SUM = 2,
  RW_ACK_ZERO_N = 4,
  RW_ACK_START_LEN = 5,
  /* ERROR: seq of the offending packet (0 if it could not be read), code RW_ERR_*, detail */
  RW_ERROR_SEQ = 0,
  RW_ERROR_CODE = 1,
  RW_ERROR_DETAIL = 2,
  RW_ERROR_LEN = 4,
  /* TICK: the sensors at tick `tick` (sums of `samples` conversions per channel, the last ones
   * before the tick), then how many duties are queued beyond it, the tick interrupt's entry
   * latency (0.5 us units, 255 = or more), cumulative counts (mod 256) of rejected host packets
   * and of invalid encoder transitions, flags RW_TICKF_* */
  RW_TICK_RUN_ID = 0,
  RW_TICK_TICK = 2,
  RW_TICK_ENCODER = 6,
  RW_TICK_CURRENT = 10,
  RW_TICK_SUPPLY = 12,
  RW_TICK_SAMPLES = 14,
  RW_TICK_LEVEL = 15,
  RW_TICK_LATENCY = 16,
  RW_TICK_RX_ERRORS = 17,
  RW_TICK_ENC_ERRORS = 18,
  RW_TICK_FLAGS = 19,
  RW_TICK_LEN = 20,
  /* STOPPED: the run ended at tick `tick` (ticks done) for `reason` RW_STOP_* with `detail` */
  RW_STOPPED_RUN_ID = 0,
  RW_STOPPED_TICK = 2,
  RW_STOPPED_REASON = 6,
  RW_STOPPED_DETAIL = 7,
  RW_STOPPED_LEN = 9,
  /* BOOT: sent once after every reset; reset cause = the MCUSR bits (RW_RESET_*) */
  RW_BOOT_PROTOCOL = 0,
  RW_BOOT_CAUSE = 1,
  RW_BOOT_LEN = 2
};

enum { RW_MODE_LOOKAHEAD = 0, RW_MODE_IMMEDIATE = 1 };
enum { RW_ADC_REF_AVCC = 1 };

/* TICK flags */
enum {
  RW_TICKF_HELD = 0x01 /* immediate mode: duty[tick] had not arrived; the previous one holds */
};

/* ERROR codes */
enum {
  RW_ERR_CRC = 1,      /* detail: packets with a bad CRC so far */
  RW_ERR_LENGTH = 2,   /* detail: the length received */
  RW_ERR_TYPE = 3,     /* detail: the type received */
  RW_ERR_STATE = 4,    /* not valid in this state; detail: the device state RW_STATE_* */
  RW_ERR_VALUE = 5,    /* a field out of range; detail: its payload offset */
  RW_ERR_VERSION = 6,  /* detail: the protocol version the firmware speaks */
  RW_ERR_RUN_ID = 7,   /* detail: the run id of the current run */
  RW_ERR_DUTY_GAP = 8, /* DUTIES starts after the queue's end; detail: low 16 bits of it */
  RW_ERR_OVERFLOW = 9  /* the receive buffer overflowed; detail: bytes dropped so far */
};

enum { RW_STATE_IDLE = 0, RW_STATE_CONFIGURED = 1, RW_STATE_STARTED = 2, RW_STATE_RUNNING = 3 };

/* STOPPED reasons */
enum {
  RW_STOP_HOST = 1,        /* the host's STOP */
  RW_STOP_UNDERRUN = 2,    /* no duty for the tick; detail: low 16 bits of that tick */
  RW_STOP_HOST_SILENT = 3, /* no valid packet for watchdog_ms; detail: watchdog_ms */
  RW_STOP_OVERCURRENT = 4, /* detail: |ADC - zero| in counts of the tripping conversion */
  RW_STOP_TX_OVERFLOW = 5, /* frames could not be sent fast enough; detail: ticks queued */
  RW_STOP_LATE_DUTY = 6    /* lookahead mode: a duty arrived for a tick already past */
};

/* BOOT reset causes (the MCUSR bits) */
enum {
  RW_RESET_POWER_ON = 0x01,
  RW_RESET_EXTERNAL = 0x02,
  RW_RESET_BROWN_OUT = 0x04,
  RW_RESET_WATCHDOG = 0x08,
  RW_RESET_JTAG = 0x10
};

/* Little-endian field access. */
static inline void rw_put_u16(uint8_t* p, uint16_t v) {
  p[0] = v & 0xFFu;
  p[1] = (v >> 8) & 0xFFu;
}
static inline void rw_put_u32(uint8_t* p, uint32_t v) {
  p[0] = v & 0xFFu;
  p[1] = (v >> 8) & 0xFFu;
  p[2] = (v >> 16) & 0xFFu;
  p[3] = (v >> 24) & 0xFFu;
}
static inline uint16_t rw_get_u16(const uint8_t* p) {
  uint16_t v = p[1];
  v = (v << 8) | p[0];
  return v;
}
static inline uint32_t rw_get_u32(const uint8_t* p) {
  uint32_t v = p[3];
  v = (v << 8) | p[2];
  v = (v << 8) | p[1];
  v = (v << 8) | p[0];
  return v;
}

/* CRC-16/CCITT-FALSE, bitwise (no table: 256 words of flash would buy nothing at 100 frames/s). */
static inline uint16_t rw_crc16_update(uint16_t crc, uint8_t byte) {
  const uint16_t b = byte;
  uint16_t c = crc ^ (b << 8);
  for (uint8_t bit = 0; bit < 8; ++bit) {
    if (c & 0x8000u) {
      c = (c << 1) ^ 0x1021u;
    } else {
      c = c << 1;
    }
  }
  return c;
}
static inline uint16_t rw_crc16(const uint8_t* data, size_t n) {
  uint16_t crc = 0xFFFFu;
  for (size_t i = 0; i < n; ++i) crc = rw_crc16_update(crc, data[i]);
  return crc;
}

/* COBS (Cheshire & Baker, 1999): `n` bytes of `in` -> `out` without any 0x00, at most n + 1 +
 * n/254 bytes; returns the encoded length. The delimiter is not written. */
static inline size_t rw_cobs_encode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t code_at = 0;
  size_t o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] != 0) {
      out[o++] = in[i];
      ++code;
    }
    /* A full block (254 data bytes) that ends the input needs no new block after it. */
    if (in[i] == 0 || (code == 0xFF && i + 1 < n)) {
      out[code_at] = code;
      code = 1;
      code_at = o++;
    }
  }
  out[code_at] = code;
  return o;
}

/* Inverse of rw_cobs_encode for one frame without its delimiter; returns the decoded length,
 * or 0 if `in` is not valid COBS (a zero byte, or a code that runs past the end) or would not
 * fit `cap`. */
static inline size_t rw_cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap) {
  size_t i = 0;
  size_t o = 0;
  while (i < n) {
    const uint8_t code = in[i++];
    if (code == 0) return 0;
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= n || in[i] == 0 || o >= cap) return 0;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) {
      if (o >= cap) return 0;
      out[o++] = 0;
    }
  }
  return o;
}

#endif /* RAPID_WIRE_H */
