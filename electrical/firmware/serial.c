#include "serial.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "wire.h"

/* 256-byte rings indexed by uint8_t: the indices wrap by themselves. */
static volatile uint8_t rx_buf[256];
static volatile uint8_t rx_head, rx_tail;
static volatile uint16_t rx_dropped;
static volatile uint8_t tx_buf[256];
static volatile uint8_t tx_head, tx_tail;

ISR(USART0_RX_vect) {
  const uint8_t b = UDR0;
  const uint8_t next = rx_head + 1;
  if (next == rx_tail) {
    if (rx_dropped != 0xFFFF) ++rx_dropped;
    return;
  }
  rx_buf[rx_head] = b;
  rx_head = next;
}

ISR(USART0_UDRE_vect) {
  if (tx_tail == tx_head) {
    UCSR0B &= (uint8_t) ~(1 << UDRIE0);
    return;
  }
  UDR0 = tx_buf[tx_tail];
  ++tx_tail;
}

void serial_init(void) {
  UBRR0 = (uint16_t)(F_CPU / (8UL * RW_BAUD) - 1);
  UCSR0A = (1 << U2X0);
  UCSR0C = (1 << UCSZ01) | (1 << UCSZ00); /* 8N1 */
  UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
}

uint8_t serial_read(uint8_t* b) {
  if (rx_tail == rx_head) return 0;
  *b = rx_buf[rx_tail];
  ++rx_tail;
  return 1;
}

uint8_t serial_rx_pending(void) {
  return rx_tail != rx_head;
}

uint16_t serial_rx_dropped(void) {
  cli();
  const uint16_t n = rx_dropped;
  sei();
  return n;
}

uint16_t serial_tx_room(void) {
  return 255u - (uint8_t)(tx_head - tx_tail);
}

void serial_write(const uint8_t* data, uint8_t n) {
  for (uint8_t i = 0; i < n; ++i) {
    tx_buf[tx_head] = data[i];
    ++tx_head;
  }
  UCSR0B |= (1 << UDRIE0);
}
