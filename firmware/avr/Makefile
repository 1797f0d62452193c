# The reference firmware for the ATmega328P (docs/firmware_avr.rst).
#   make -C firmware/avr                      the fixed-point firmware from generated/c
#   make -C firmware/avr GEN=/path/to/c       another robot's generated tree
#   make -C firmware/avr VARIANT=float        the float controller (omip_period, single)
#   make -C firmware/avr LAW=outer RATE_HZ=200  another law (lqr, outer, adaptive), rate
#   make -C firmware/avr SMALL=1              the fixed point's products called (less flash,
#                                             more cycles: docs/firmware.rst)
#   make -C firmware/avr flash PORT=/dev/ttyUSB0   avrdude over an Arduino-style bootloader
# Debian: gcc-avr, avr-libc, binutils-avr (avrdude to flash).
GEN ?= ../../generated/c
OUT ?= build
VARIANT ?= fixed
LAW ?= lqr
RATE_HZ ?=
SLOW_CYCLES ?= 0
SMALL ?=
MCU = atmega328p
F_CPU = 16000000UL
CC = avr-gcc
SIZE = avr-size
OBJCOPY = avr-objcopy

LAW_outer = OMIP_LAW_OUTER
LAW_lqr = OMIP_LAW_LQR
LAW_adaptive = OMIP_LAW_ADAPTIVE
ifeq ($(LAW_$(LAW)),)
$(error LAW=$(LAW) is not one of outer, lqr, adaptive)
endif
ifeq ($(VARIANT),fixed)
CONTROLLER = $(GEN)/omip_fixed.c
else ifeq ($(VARIANT),float)
CONTROLLER = $(GEN)/omip_controller.c
VARIANT_FLAGS = -DOMIP_FW_FLOAT
else
$(error VARIANT=$(VARIANT) is not one of fixed, float)
endif

CFLAGS = -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -mcall-prologues -mrelax -std=c99 \
	-Wall -Wextra -Werror -DOMIP_SINGLE -DOMIP_FW_LAW=$(LAW_$(LAW)) -DOMIP_FW_SLOW_CYCLES=$(SLOW_CYCLES) \
	$(if $(RATE_HZ),-DOMIP_FW_RATE_HZ=$(RATE_HZ)) $(if $(SMALL),-DOMIP_Q_SMALL) $(VARIANT_FLAGS) \
	-ffunction-sections -fdata-sections -I. -I$(GEN)
# the firmware's own sources: stricter still (the generated ones are checked by their tests)
OWN_FLAGS = -Wshadow -Wstrict-prototypes -Wconversion -Wno-sign-conversion
LDFLAGS = -Wl,--gc-sections
ELF = $(OUT)/omip_fw.elf
OBJ = $(OUT)/main.o $(OUT)/omip_fw.o $(OUT)/controller.o

all: $(ELF) $(OUT)/omip_fw.hex
	@$(SIZE) --format=avr --mcu=$(MCU) $(ELF) | grep -E "Program|Data"

HEADERS = omip_fw.h $(GEN)/omip_board.h $(GEN)/omip.h $(wildcard $(GEN)/omip_fixed.h)

$(OUT)/%.o: %.c $(HEADERS) | $(OUT)
	$(CC) $(CFLAGS) $(OWN_FLAGS) -c -o $@ $<

$(OUT)/controller.o: $(CONTROLLER) $(HEADERS) | $(OUT)
	$(CC) $(CFLAGS) -c -o $@ $<

$(OUT):
	mkdir -p $@

$(ELF): $(OBJ)
	$(CC) $(CFLAGS) -o $@ $^ $(LDFLAGS)

$(OUT)/omip_fw.hex: $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

flash: $(OUT)/omip_fw.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf $(OUT)

.PHONY: all flash clean
