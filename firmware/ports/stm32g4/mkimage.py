#!/usr/bin/env python3
"""Fill the application image header (firmware/bootloader/bl_core.h) after linking.

Reads the raw image (objcopy -O binary of the application ELF, starting at the
application area), writes image_size and the CRC-32 into the header at 0x200,
and writes the patched .bin plus the header bytes alone (for
`objcopy --update-section .app_header=...` on the ELF, so .elf, .bin and .hex
carry the same header). Refuses images without the header magic or larger than
the area.

The application area size is read from the ELF's __app_area_size symbol
(linker script), so the limit has one definition.

Usage: mkimage.py NM ELF IN.bin OUT.bin OUT_HEADER.bin
"""
import struct
import subprocess
import sys
import zlib

HDR_OFF = 0x200
MAGIC = 0x4D494441
CRC_OFF = HDR_OFF + 28


def main() -> int:
    if len(sys.argv) != 6:
        print(__doc__)
        return 2
    nm, elf = sys.argv[1], sys.argv[2]
    del sys.argv[1:3]
    syms = subprocess.run([nm, elf], check=True, capture_output=True, text=True).stdout.split("\n")
    area = next(int(ln.split()[0], 16) for ln in syms if ln.endswith(" __app_area_size"))
    img = bytearray(open(sys.argv[1], "rb").read())
    if len(img) < HDR_OFF + 32:
        print(f"mkimage: {sys.argv[1]}: {len(img)} bytes, too short for a header at 0x{HDR_OFF:x}")
        return 1
    magic, ver = struct.unpack_from("<II", img, HDR_OFF)
    if magic != MAGIC or ver != 1:
        print(f"mkimage: {sys.argv[1]}: no image header at 0x{HDR_OFF:x} (magic 0x{magic:08x}, version {ver})")
        return 1
    if len(img) > area:
        print(f"mkimage: {sys.argv[1]}: {len(img)} bytes exceed the application area of {area} bytes")
        return 1
    struct.pack_into("<I", img, HDR_OFF + 8, len(img))
    crc = zlib.crc32(bytes(img[:CRC_OFF]))
    crc = zlib.crc32(bytes(img[CRC_OFF + 4:]), crc)
    struct.pack_into("<I", img, CRC_OFF, crc)
    open(sys.argv[2], "wb").write(img)
    open(sys.argv[3], "wb").write(img[HDR_OFF:HDR_OFF + 32])
    print(f"mkimage: {sys.argv[2]}: {len(img)} bytes, crc32 0x{crc:08x}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
