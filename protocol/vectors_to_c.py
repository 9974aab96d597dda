#!/usr/bin/env python3
"""Turn protocol/vectors/v1.vec into a C header for the C tests (build time only).

The C tests must also run on a Cortex-M4F under QEMU, without a file system,
so the vectors are compiled in. The header is generated into build/, never
committed: the .vec file stays the one source.
"""

from __future__ import annotations

import sys
from pathlib import Path


def main(src: str, dst: str) -> int:
    rows = []
    for n, raw in enumerate(Path(src).read_text().splitlines(), 1):
        if not raw.strip() or raw.startswith("#"):
            continue
        parts = raw.split()
        if len(parts) < 5:
            raise SystemExit(f"{src}:{n}: expected KIND MESSAGE NODE HEX EXPECT [SIG=VAL...]")
        kind, msg, node, hexs, expect = parts[:5]
        data = bytes.fromhex(hexs)
        sigs = []
        for kv in parts[5:]:
            k, v = kv.split("=", 1)
            if any(c in v for c in ".eE") and not v.lstrip("-").isdigit():
                sigs.append(f'{{"{k}", 0, {float(v)!r}f, 0}}')
            else:
                sigs.append(f'{{"{k}", {int(v)}LL, {float(int(v))!r}f, 1}}')
        body = ", ".join(f"0x{b:02x}" for b in data) or "0"
        sig_body = ", ".join(sigs) or '{"", 0, 0.0f, 0}'
        rows.append(f'    {{"{kind}", "{msg}", {int(node)}u, {len(data)}u, {{{body}}}, "{expect}", {len(sigs)}u, '
                    f'{{{sig_body}}}, {n}}},')
    out = ["/* Generated from protocol/vectors/v1.vec by protocol/vectors_to_c.py; do not edit. */",
           "#include <stdint.h>",
           "typedef struct { const char *name; long long ival; float fval; int is_int; } vec_sig_t;",
           "typedef struct { const char *kind; const char *msg; uint8_t node; uint8_t len; uint8_t data[64];",
           "                 const char *expect; uint8_t nsig; vec_sig_t sig[40]; int line; } vec_t;",
           "static const vec_t vectors[] = {", *rows, "};",
           f"#define VECTOR_COUNT {len(rows)}u", ""]
    Path(dst).parent.mkdir(parents=True, exist_ok=True)
    Path(dst).write_text("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
