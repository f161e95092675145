/* Every pin and hardware resource of the rapid USB bench on an Arduino Mega 2560 (ATmega2560,
 * 16 MHz): the one place to change when rewiring. Wiring: electrical/README.md, "USB bench". */
#ifndef RAPID_BOARD_H
#define RAPID_BOARD_H

#include <avr/io.h>

/* Encoder A/B: INT4/INT5 (Mega pins 2 and 3), any edge -> quadrature x4 in the ISR. */
#define ENC_PIN_REG PINE
#define ENC_PORT PORTE
#define ENC_DDR DDRE
#define ENC_A_BIT PE4
#define ENC_B_BIT PE5

/* TB6612FNG: PWMA from OC4A (pin 6, Timer4 fast PWM, TOP = ICR4), AIN1 pin 7, AIN2 pin 8,
 * STBY pin 9, all on port H. Fit a 10 kOhm pull-down on STBY: while the MCU is in reset or in
 * the bootloader its pins float, and the bridge must stay off. */
#define BRIDGE_PORT PORTH
#define BRIDGE_DDR DDRH
#define PWM_BIT PH3
#define IN1_BIT PH4
#define IN2_BIT PH5
#define STBY_BIT PH6

/* Tick marker: toggled at every tick (pin 13, the on-board LED; a scope shows the tick). */
#define MARK_PORT PORTB
#define MARK_PIN PINB
#define MARK_DDR DDRB
#define MARK_BIT PB7

/* Analog inputs (AVCC reference): A0 = filtered ACS712 output, A1 = supply divider. */
#define ADC_CURRENT_MUX 0
#define ADC_SUPPLY_MUX 1
#define ADC_REFS (1 << REFS0) /* AVCC with the board's capacitor on AREF */
#define ADC_REF_MV 5000       /* nominal AVCC; the host's bench file has the measured value */
/* Prescaler 128: 125 kHz ADC clock (inside the 50-200 kHz of full 10-bit resolution), one
 * conversion per 13 ADC clocks = 104 us. */
#define ADC_PRESCALE_BITS ((1 << ADPS2) | (1 << ADPS1) | (1 << ADPS0))
#define ADC_CLOCK_HZ (F_CPU / 128)

/* Tick clock: Timer1 in CTC mode at F_CPU/8 = 2 MHz; period = OCR1A + 1 counts. */
#define TICK_CLOCK_HZ (F_CPU / 8)
#define TICK_PRESCALE_BITS (1 << CS11)
#define TICK_MIN_PERIOD 2000u  /* 1 kHz: the UART and the frame work set the limit */
#define TICK_MAX_PERIOD 65535u /* 30.5 Hz: the 16-bit counter */

/* PWM: 16 MHz / 500 = 32 kHz (the TB6612FNG carrier of section 5.3.2), 500 duty steps. */
#define PWM_TOP 499u

#endif /* RAPID_BOARD_H */
