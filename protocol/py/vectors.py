"""Reader of the shared test vectors (protocol/vectors/v1.vec) and their Python check."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .codec import PROTOCOL_DIR, Protocol
from .errors import CrcError, FrameTooLong, FrameTooShort, ProtocolError, UnknownFrameId, ValueOutOfRange

VECTORS_PATH = PROTOCOL_DIR / "vectors" / "v1.vec"
EXPECT_ERRORS = {"short": FrameTooShort, "long": FrameTooLong, "crc": CrcError, "range": ValueOutOfRange,
                 "unknown_id": UnknownFrameId}


@dataclass(frozen=True)
class Vector:
    line: int
    kind: str
    message: str
    node: int
    data: bytes
    expect: str
    values: dict[str, float | int]


def read_vectors(path: str | Path = VECTORS_PATH) -> list[Vector]:
    out = []
    for n, raw in enumerate(Path(path).read_text().splitlines(), 1):
        if not raw.strip() or raw.startswith("#"):
            continue
        parts = raw.split()
        if len(parts) < 5:
            raise ProtocolError(f"{path}:{n}: expected KIND MESSAGE NODE HEX EXPECT [SIG=VAL ...]")
        vals: dict[str, float | int] = {}
        for kv in parts[5:]:
            k, v = kv.split("=", 1)
            vals[k] = int(v) if v.lstrip("-").isdigit() else float(v)
        out.append(Vector(n, parts[0], parts[1], int(parts[2]), bytes.fromhex(parts[3]), parts[4], vals))
    return out


def check_vector(proto: Protocol, v: Vector) -> str | None:
    """None when the codec agrees with the vector, else what differs."""
    can_id = proto.frame_id(v.message, v.node)
    if v.kind == "reject":
        try:
            proto.decode(can_id, v.data)
        except EXPECT_ERRORS[v.expect]:
            return None
        except ProtocolError as exc:
            return f"line {v.line}: expected {v.expect}, got {type(exc).__name__}: {exc}"
        return f"line {v.line}: expected {v.expect}, decoded without error"
    data, clipped = proto.encode(v.message, {k: x for k, x in v.values.items() if k != "E2eCrc"}, v.node)
    if data != v.data:
        return f"line {v.line}: encoded {data.hex()} != {v.data.hex()}"
    if (v.kind == "saturate") != bool(clipped):
        return f"line {v.line}: clipping reported {clipped} for kind {v.kind}"
    if v.kind == "roundtrip":
        dec = proto.decode(can_id, v.data)
        for k, want in v.values.items():
            got = dec.values[k]
            sig = proto.db.get_message_by_name(v.message).get_signal_by_name(k)
            if abs(got - want) > 0.5 * sig.scale + 1e-9:
                return f"line {v.line}: {k} decoded {got}, vector {want}"
    return None


def check_vectors(path: str | Path = VECTORS_PATH) -> tuple[int, list[str]]:
    proto = Protocol()
    fails = [f for f in (check_vector(proto, v) for v in read_vectors(path)) if f]
    return len(read_vectors(path)) - len(fails), fails
