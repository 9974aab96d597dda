"""acceldrive.protocol.fast gives exactly acceldrive.protocol's bytes and decode, errors included."""

from __future__ import annotations

import random

import can
import pytest

from acceldrive.protocol import PROTOCOL, ProtocolError
from acceldrive.protocol.fast import FAST_MESSAGES, FastFeedbackDecoder


def _frames(rng: random.Random):
    for name in FAST_MESSAGES:
        n = PROTOCOL.length(name)
        for node in (0, 1, 7, 31):
            cid = PROTOCOL.frame_id(name, node)
            for _ in range(300):
                data = bytes(rng.randrange(256) for _ in range(n))
                yield can.Message(arbitration_id=cid, data=data, is_extended_id=False, is_fd=n > 8)
            # edge values: limits of each int field and sign bits
            for data in (bytes(n), bytes([0xFF] * n), bytes([0x7F] * n), bytes([0x00, 0x80] * (n // 2))):
                yield can.Message(arbitration_id=cid, data=data, is_extended_id=False, is_fd=n > 8)


def test_fast_decoder_equals_protocol_decode_on_random_and_edge_frames():
    fast = FastFeedbackDecoder()
    rng = random.Random(4)
    checked = errors = 0
    for msg in _frames(rng):
        try:
            want = PROTOCOL.decode_frame(msg)
        except ProtocolError as exc:
            with pytest.raises(type(exc)):
                fast.decode(msg)
            errors += 1
            continue
        got = fast.decode(msg)
        assert (got.name, got.node, got.can_id) == (want.name, want.node, want.can_id)
        assert got.values == want.values  # same floats bit for bit, same ints
        assert [type(v) for v in got.values.values()] == [type(v) for v in want.values.values()]
        checked += 1
    assert checked > 3000 and errors > 0  # 00 80 pairs put raw -32768 in the torques: outside the DBC limits


def test_fast_decoder_hands_other_frames_and_bad_lengths_to_the_protocol():
    fast = FastFeedbackDecoder()
    sync = PROTOCOL.make_sync(5, 1234)
    assert fast.decode(sync) == PROTOCOL.decode_frame(sync)
    short = can.Message(arbitration_id=PROTOCOL.frame_id("FbFd", 3), data=bytes(15), is_extended_id=False, is_fd=True)
    with pytest.raises(ProtocolError):
        fast.decode(short)


def test_fast_ref_encoder_gives_the_bytes_of_make_accref():
    from acceldrive.protocol.fast import FastRefEncoder
    enc = FastRefEncoder()
    rng = random.Random(7)
    specials = [0.0, -0.0, 0.025, -0.025, 0.075, 1638.35, -1638.35, 1e6, -1e6, float("nan"), 12.34]
    n = 0
    for fd_bus in (True, False):
        for n_slots in ((1, 3, 7, 15, 31) if fd_bus else (1, 2, 3)):
            for trial in range(60):
                vals = [rng.choice(specials) if rng.random() < 0.3 else rng.uniform(-2000, 2000)
                        for _ in range(n_slots)]
                group, counter = rng.randrange(32), rng.randrange(15)
                want, _ = PROTOCOL.make_accref(group, vals, counter, fd_bus=fd_bus)
                got = enc.make_accref(group, vals, counter, fd_bus)
                assert (got.arbitration_id, bytes(got.data), got.is_fd, got.bitrate_switch) == \
                    (want.arbitration_id, bytes(want.data), want.is_fd, want.bitrate_switch), (vals, fd_bus)
                n += 1
    assert n == 60 * 8
    with pytest.raises(ProtocolError):
        enc.make_accref(0, [1.0], 15, True)


def test_fast_sync_gives_the_bytes_of_make_sync():
    from acceldrive.protocol.fast import FastRefEncoder
    enc = FastRefEncoder()
    for counter, t_us in [(0, 0), (1, 1000), (65535, 2**32 - 1), (65536 + 7, 2**32 + 5), (12345, 987654321)]:
        for fd_bus in (False, True):
            want = PROTOCOL.make_sync(counter, t_us, fd_bus=fd_bus)
            got = enc.make_sync(counter, t_us, fd_bus)
            assert (got.arbitration_id, bytes(got.data), got.is_fd, got.bitrate_switch) == \
                (want.arbitration_id, bytes(want.data), want.is_fd, want.bitrate_switch)


@pytest.mark.parametrize("name", ["SensForce", "SensImu", "FbFd", "Heartbeat"])
def test_fast_encoder_gives_the_bytes_of_protocol_encode(name):
    from acceldrive.protocol.fast import FastEncoder

    enc = FastEncoder(name)
    m = PROTOCOL.db.get_message_by_name(name)
    rng = random.Random(7)
    for _ in range(400):
        values = {}
        for sg in m.signals:
            span = float(sg.maximum - sg.minimum)
            values[sg.name] = (rng.uniform(float(sg.minimum) - 0.2 * span, float(sg.maximum) + 0.2 * span)
                               if sg.scale != 1 else rng.randrange(int(sg.minimum), int(sg.maximum) + 1))
        if rng.random() < 0.1:
            values[m.signals[0].name] = float("nan")
        if rng.random() < 0.2:
            values.pop(m.signals[-1].name)
        assert enc.encode(values) == PROTOCOL.encode(name, values)[0], values
    with pytest.raises(ProtocolError):
        enc.encode({"NoSuchSignal": 1.0})
    with pytest.raises(ValueError, match="E2E"):
        FastEncoder("AccRefFd16")
