"""Tools a drive user needs: CAN log inspection and flashing drive boards.

Modules:
  frames      FrameTable, the columnar (numpy) form of a CAN log every tool works on
  logread     read_log(path): fast readers for BLF and candump .log, python-can for the rest
  decode      FastDecoder: vectorised DBC decoding built from a cantools database at run time
  inspect     analyse(): counts, rates, jitter, SYNC latency, E2E gaps, CRC, heartbeat events, bus load
  busbits     time on the wire per frame (acceldrive.protocol.busload's model)
  plot, export  signals over time as PNG; CSV and NPZ
  synthlog    synthetic robot logs with known faults (tests, benchmark, `log synth`)
  log_cli     `acceldrive log inspect|plot|export|synth`
  image       firmware images: .bin, Intel HEX and ELF (program headers) -> memory segments; chip models
  stm32rom    STM32 ROM bootloader client (ST AN3155) over pyserial, flash_image() with resume
  canflash    CAN flashing: EnterBootloader, then the project's CAN bootloader protocol (BlCmd/BlResp/BlData)
  flash_cli   `acceldrive flash serial|can`
See README.md in this folder for examples.
"""
