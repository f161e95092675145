# The USB bench firmware (ATmega2560), built by its own Makefile with avr-gcc into this build
# tree: the HIL tests (tests/hil/) run this ELF in simavr. `make -C electrical/firmware` builds
# the same files for flashing (see the Makefile and electrical/README.md).
find_program(RAPID_AVR_GCC avr-gcc DOC "Debian gcc-avr (scripts/install-deps.sh)" REQUIRED)
find_program(RAPID_MAKE NAMES make gmake REQUIRED)
set(RAPID_FIRMWARE_DIR ${CMAKE_CURRENT_BINARY_DIR})
set(RAPID_FIRMWARE_ELF ${RAPID_FIRMWARE_DIR}/rapid-bench.elf CACHE INTERNAL "firmware ELF")
set(firmware_sources main.c realtime.c serial.c board.h realtime.h serial.h wire.h Makefile)
list(TRANSFORM firmware_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
add_custom_command(
  OUTPUT ${RAPID_FIRMWARE_ELF} ${RAPID_FIRMWARE_DIR}/rapid-bench.hex
  COMMAND ${RAPID_MAKE} --no-print-directory -C ${CMAKE_CURRENT_SOURCE_DIR}
          BUILD=${RAPID_FIRMWARE_DIR} CC=${RAPID_AVR_GCC}
  DEPENDS ${firmware_sources}
  COMMENT "Building the USB bench firmware (avr-gcc)"
  VERBATIM)
add_custom_target(firmware ALL DEPENDS ${RAPID_FIRMWARE_ELF})
