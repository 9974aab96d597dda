#!/bin/sh
# Runs one Cortex-M4F test image on QEMU mps2-an386 with semihosting; the
# image's exit code (SYS_EXIT_EXTENDED) is this script's exit code. A hang is
# cut after 120 s and fails (exit 124).
elf="$1"
echo "qemu mps2-an386 (Cortex-M4F): $(basename "$elf")"
timeout 120 qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
  -semihosting-config enable=on,target=native -kernel "$elf"
rc=$?
[ $rc -eq 124 ] && echo "qemu: $(basename "$elf") timed out"
exit $rc
