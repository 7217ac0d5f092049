# Builds the SMCSPO controller with the C compiler and libc/libm only.
# -ffp-contract=off: no fused multiply-adds, the arithmetic of the offline closed loop.
CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wno-unused-parameter -Wno-unused-variable -Wno-unused-function -ffp-contract=off
LDLIBS = -lm
SOURCES = main.c protocol.c smcspo.c stewart_fk.c

smcspo_controller: $(SOURCES) protocol.h deploy_config.h smcspo.h stewart_fk.h
	$(CC) $(CFLAGS) -o $@ $(SOURCES) $(LDLIBS)

clean:
	rm -f smcspo_controller

.PHONY: clean
