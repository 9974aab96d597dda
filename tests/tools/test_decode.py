"""FastDecoder: equal to cantools and to acceldrive.protocol, built from the DBC at run time."""

from __future__ import annotations

import random

import can
import cantools
import numpy as np
import pytest

from acceldrive.protocol import PROTOCOL, e2e_crc
from acceldrive.tools.decode import FastDecoder, encode_rows, protocol_dbc_path
from acceldrive.tools.frames import from_messages
from acceldrive.tools.inspect import e2e_crc8

EXTRA_DBC = '''VERSION ""
NS_ :
BS_:
BU_: A
BO_ 2566844926 ExtMsg: 8 A
 SG_ BeSigned : 7|12@0- (0.5,-3) [0|0] "x" A
 SG_ BeU : 11|20@0+ (1,0) [0|0] "" A
 SG_ Le32 : 32|32@1+ (2,1) [0|0] "" A
BO_ 1792 FloatMsg: 8 A
 SG_ F32 : 0|32@1- (1,0) [0|0] "" A
 SG_ Odd : 35|13@1- (0.1,0) [0|0] "" A
 SG_ BeOdd : 53|9@0+ (1,0) [0|0] "" A
SIG_VALTYPE_ 1792 F32 : 1;
'''


@pytest.fixture(scope="module")
def extra(tmp_path_factory):
    p = tmp_path_factory.mktemp("dbc") / "extra.dbc"
    p.write_text(EXTRA_DBC)
    return p


def _random_frames(dbs, n, seed):
    rng = random.Random(seed)
    msgs = []
    for i in range(n):
        db, node_bits = rng.choice(dbs)
        m = rng.choice(db.messages)
        fid = m.frame_id | (rng.randint(0, 31) if node_bits and m.name != "Sync" else 0)
        msgs.append(can.Message(timestamp=i * 1e-4, arbitration_id=fid, is_extended_id=m.is_extended_frame,
                                is_fd=m.length > 8, data=bytes(rng.getrandbits(8) for _ in range(m.length))))
    return msgs


def test_equal_to_cantools_on_random_payloads(extra):
    dec = FastDecoder.from_files([extra])
    proto_db = cantools.database.load_file(str(protocol_dbc_path()))
    extra_db = cantools.database.load_file(str(extra))
    table = from_messages(_random_frames([(proto_db, True), (extra_db, False)], 12000, seed=2))
    res = dec.decode(table)
    assert len(res.unknown_rows) == 0
    assert {"ExtMsg", "FloatMsg", "FbMotion", "Heartbeat", "AccRefFd64"} <= set(res.messages)
    compared = 0
    for name, dm in res.messages.items():
        cm = dm.plan.cantools_msg
        for j, row in enumerate(dm.rows):
            ref = cm.decode(bytes(table.data[row, :table.length[row]]), decode_choices=False)
            for sig, v in ref.items():
                got = dm.signals[sig][j]
                assert got == v or (v != v and got != got), (name, sig, got, v)
                assert isinstance(v, float) or dm.signals[sig].dtype.kind in "iu", (name, sig)
                compared += 1
    assert compared > 50000


def test_node_bits_and_exact_ids(decoder):
    msgs = [PROTOCOL.make_sync(counter=5, host_time_us=1234),
            PROTOCOL.to_message("FbMotion", {"PosCounts": -7, "MotorVel": 0.25, "SyncEcho": 5}, node=9),
            can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01")]
    res = decoder.decode(from_messages(msgs))
    assert int(res.messages["FbMotion"].node[0]) == 9
    assert res.messages["FbMotion"].signals["MotorVel"][0] == pytest.approx(0.25, abs=5e-5)
    assert int(res.messages["Sync"].signals["HostTime"][0]) == 1234
    assert list(res.unknown_rows) == [2]


def test_equal_to_protocol_decode_frame(decoder):
    """Frames built by the protocol package decode to the values its own decoder gives."""
    rng = np.random.default_rng(4)
    msgs = []
    for k in range(300):
        node = int(rng.integers(1, 31))
        msgs.append(PROTOCOL.to_message("FbTorque", {"MotorTauDis": float(rng.uniform(-3, 3)),
                                                     "MotorTauReac": float(rng.uniform(-3, 3)),
                                                     "CurRef": float(rng.uniform(-30, 30)), "StFault": k % 2,
                                                     "SyncEchoT": k % 256}, node=node))
        msgs.append(PROTOCOL.make_accref(group=k % 4, acc_rad_s2=list(rng.uniform(-100, 100, 3)), counter=k % 15,
                                         fd_bus=False)[0])
    res = decoder.decode(from_messages(msgs))
    for name, dm in res.messages.items():
        for j, row in enumerate(dm.rows):
            ref = PROTOCOL.decode_frame(msgs[row])
            assert ref.name == name and ref.node == int(dm.node[j])
            for sig, v in ref.values.items():
                assert dm.signals[sig][j] == pytest.approx(v, rel=0, abs=1e-12), (name, sig)


def test_vectorised_crc_equals_protocol_crc(decoder):
    plan = decoder.by_name["AccRefFd64"]
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, (200, 64), dtype=np.uint8)
    ids = (plan.frame_id | rng.integers(0, 32, 200)).astype(np.uint32)
    lens = rng.choice([8, 16, 32, 64], 200).astype(np.uint8)
    got = e2e_crc8(ids, data, lens)
    for i in range(200):
        assert int(got[i]) == e2e_crc(int(ids[i]), bytes(data[i, :lens[i]]))


def test_short_frames_counted_and_dropped(decoder):
    msgs = [PROTOCOL.make_sync(counter=1, host_time_us=2), can.Message(arbitration_id=0x000, is_extended_id=False, data=b"\x01\x02")]
    res = decoder.decode(from_messages(msgs))
    assert res.short == {"Sync": 1}
    assert len(res.messages["Sync"]) == 1


def test_encode_rows_round_trip(decoder):
    plan = decoder.by_name["FbFd"]
    vals = {"PosCounts": np.array([-5, 2**31 - 1]), "MotorVel": np.array([-1.2345, 400.0]),
            "MotorTauDis": np.array([0.5, -3.0]), "StFault": np.array([1, 0])}
    data = encode_rows(plan, vals, 2)
    for i in range(2):
        ref = plan.cantools_msg.decode(bytes(data[i]), decode_choices=False)
        assert ref["PosCounts"] == vals["PosCounts"][i]
        assert ref["MotorVel"] == pytest.approx(vals["MotorVel"][i], abs=5e-5)
        assert ref["MotorTauDis"] == pytest.approx(vals["MotorTauDis"][i], abs=1e-4)
        assert ref["StFault"] == vals["StFault"][i]
