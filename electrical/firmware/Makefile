# rapid USB bench firmware for the Arduino Mega 2560 (ATmega2560, 16 MHz), with Debian's gcc-avr
# and avr-libc; no Arduino IDE.
#
#   make                         build/rapid-bench.elf and build/rapid-bench.hex
#   make BUILD=/some/dir         build elsewhere (CMake builds it into its build tree)
#   make flash PORT=/dev/ttyACM0 write it through the board's bootloader with avrdude
#
# Flashing runs exactly:
#   avrdude -p atmega2560 -c wiring -P /dev/ttyACM0 -b 115200 -D -U flash:w:build/rapid-bench.hex:i
# (-c wiring: the Mega's STK500v2 bootloader, reset by the port's DTR; -D: the bootloader erases.)

MCU := atmega2560
F_CPU := 16000000UL
BUILD ?= build
PORT ?= /dev/ttyACM0

CC := avr-gcc
OBJCOPY := avr-objcopy
SIZE := avr-size

CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -std=gnu11 -Os -g -Wall -Wextra -Wshadow -Werror \
          -ffunction-sections -fdata-sections
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

SOURCES := main.c realtime.c serial.c
HEADERS := board.h realtime.h serial.h wire.h
OBJECTS := $(SOURCES:%.c=$(BUILD)/%.o)

all: $(BUILD)/rapid-bench.hex

$(BUILD)/%.o: %.c $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/rapid-bench.elf: $(OBJECTS)
	$(CC) $(LDFLAGS) $(OBJECTS) -o $@
	$(SIZE) $@

$(BUILD)/rapid-bench.hex: $(BUILD)/rapid-bench.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

flash: $(BUILD)/rapid-bench.hex
	avrdude -p $(MCU) -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)

.PHONY: all flash clean
