/* UART0 at RW_BAUD (the board's USB-serial bridge), interrupt-driven, with a receive ring fed by
 * the RX interrupt and a transmit ring drained by the data-register-empty interrupt. */
#ifndef RAPID_SERIAL_H
#define RAPID_SERIAL_H

#include <stdint.h>

void serial_init(void);
/* Next received byte into *b; returns 0 if none. */
uint8_t serial_read(uint8_t* b);
uint8_t serial_rx_pending(void);
/* Bytes dropped because the receive ring was full (saturating). */
uint16_t serial_rx_dropped(void);
/* Free room in the transmit ring. */
uint16_t serial_tx_room(void);
/* Queues n bytes; the caller checked serial_tx_room(). */
void serial_write(const uint8_t* data, uint8_t n);

#endif /* RAPID_SERIAL_H */
