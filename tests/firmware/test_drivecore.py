"""acceldrive.drivecore: the firmware through its batched host API."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acceldrive.drivecore import DriveBank, ParamError, VelEstimator, vel_n_opt, vel_replay
from acceldrive.protocol import PROTOCOL

J, KT, CPR, DT = 0.003, 0.0603, 2000, 100e-6


def enable(bank: DriveBank, node: int = 1) -> None:
    bank.rx_all(PROTOCOL.make_command(node, "Enable"))


def test_boot_frames_and_nodes() -> None:
    bank = DriveBank(3, node_ids=[4, 5, 6])
    bank.step(np.zeros(3, dtype=np.int32))
    frames = bank.tx()
    ids = sorted(m.arbitration_id for _, m in frames)
    assert ids == sorted([0x2A4, 0x284, 0x2A5, 0x285, 0x2A6, 0x286])  # Identity + Heartbeat each
    assert [bank.status(k).node_id for k in range(3)] == [4, 5, 6]
    assert all(bank.status(k).state == "Idle" for k in range(3))


def test_closed_loop_acceleration_control() -> None:
    """1-DOF rigid rotor with a constant load: the drive makes it follow the
    acceleration reference; the observer finds the load torque."""
    bank = DriveBank(1)
    bank.set_param(0, "dob_cutoff_rad_s", 100.0)
    bank.set_param(0, "vel_filter_cutoff_rad_s", 100.0)
    bank.step(np.zeros(1, dtype=np.int32))
    enable(bank)
    theta = w = 0.0
    tau_l = 0.05
    w_log, wref_log, tau_log = [], [], []
    wref = 0.0
    counter = 0
    for k in range(30000):  # 3 s
        if k % 10 == 0:
            aref = 20.0 * math.sin(2 * math.pi * 1.0 * k * DT)
            msg, _ = PROTOCOL.make_accref(0, [aref], counter, form="AccRefFd16")
            counter = (counter + 1) % 15
            assert bank.rx_all(msg) == 0
        cur = float(bank.step(np.array([math.floor(theta * CPR / (2 * math.pi))]))[0])
        a = (KT * cur - tau_l) / J
        theta += w * DT + 0.5 * a * DT * DT
        w += a * DT
        wref += aref * DT
        w_log.append(w)
        wref_log.append(wref)
        if k >= 10000 and k % 100 == 0:
            tau_log.append(bank.status(0).tau_dis_Nm)
        bank.tx()
    st = bank.status(0)
    assert st.state == "Enabled"
    assert st.cnt_ref_ok == 3000
    assert float(np.mean(tau_log)) == pytest.approx(tau_l, abs=0.002)
    # velocity follows the integral of the reference (offset from the start-up transient removed)
    err = np.array(w_log[10000:]) - np.array(wref_log[10000:])
    err -= err.mean()
    assert np.sqrt(np.mean(err ** 2)) < 0.15  # rad/s, reference swing +-3.2 rad/s


def test_feedback_on_sync_and_rejections() -> None:
    bank = DriveBank(1)
    bank.step(np.zeros(1, dtype=np.int32))
    bank.tx()
    bank.step(np.array([1234]))
    assert bank.rx_all(PROTOCOL.make_sync(513, 1000)) == 0
    frames = [m for _, m in bank.tx()]
    fb = [PROTOCOL.decode_frame(m) for m in frames if m.arbitration_id == 0x141]
    assert len(fb) == 1
    assert fb[0].values["PosCounts"] == 1234
    assert fb[0].values["SyncEcho"] == 513 % 256
    msg, _ = PROTOCOL.make_accref(0, [1.0], 3, form="AccRefFd16")
    bad = bytearray(msg.data)
    bad[4] ^= 0x01
    msg_bad = msg.__class__(arbitration_id=msg.arbitration_id, data=bytes(bad), is_fd=True, is_extended_id=False)
    assert bank.rx(0, msg_bad) == -3  # AD_ERR_CRC
    assert bank.rx(0, msg) == 0
    assert bank.rx(0, msg) == -5  # AD_ERR_SEQ_REPEAT
    st = bank.status(0)
    assert (st.cnt_crc_err, st.cnt_seq_err, st.cnt_ref_ok) == (1, 1, 1)


def test_watchdog_safe_action() -> None:
    bank = DriveBank(1)
    bank.step(np.zeros(1, dtype=np.int32))
    enable(bank)
    bank.step_n(np.zeros(1, dtype=np.int32), 29)
    assert bank.status(0).state == "Enabled"
    bank.step_n(np.zeros(1, dtype=np.int32), 2)
    st = bank.status(0)
    assert st.state == "SafeStop" and st.safe_action and st.cnt_watchdog == 1
    bank.step_n(np.zeros(1, dtype=np.int32), 2000)
    st = bank.status(0)
    assert st.state == "Fault" and st.fault_bits & 0x01 and st.cur_ref_A == 0.0


def test_params_and_clamp() -> None:
    bank = DriveBank(2)
    with pytest.raises(ParamError) as exc:
        bank.set_param(0, "current_limit_A", 50.0)
    assert exc.value.code == 2 and exc.value.result == "OutOfRange"
    with pytest.raises(ParamError) as exc:
        bank.set_param(0, "fw_version", 1)
    assert exc.value.result == "ReadOnly"
    with pytest.raises(KeyError):
        bank.set_param(0, "no_such_param", 1)
    bank.set_param(1, "current_limit_A", 0.5)
    assert bank.get_param(1, "current_limit_A") == pytest.approx(0.5)
    assert bank.get_param(0, "watchdog_timeout_us") == 3000
    bank.step(np.zeros(2, dtype=np.int32))
    bank.rx_all(PROTOCOL.make_command(1, "Enable"))
    bank.rx_all(PROTOCOL.make_command(2, "Enable"))
    msg, _ = PROTOCOL.make_accref(0, [1600.0], 0, form="AccRefFd16")
    bank.rx_all(msg)
    cur = bank.step(np.zeros(2, dtype=np.int32)).copy()
    assert cur[0] == pytest.approx(5.0) and cur[1] == pytest.approx(0.5)  # both drives read slot 0
    assert bank.status(1).clamped
    with pytest.raises(ParamError) as exc:
        bank.set_param(0, "vel_method", 0)
    assert exc.value.result == "NotAllowedWhileEnabled"


def test_save_and_reboot_keeps_params() -> None:
    bank = DriveBank(1)
    bank.set_param(0, "safe_damping_1_s", 12.5)
    bank.save_params(0)
    bank.set_param(0, "safe_damping_1_s", 30.0)
    bank.reboot(0)
    assert bank.get_param(0, "safe_damping_1_s") == pytest.approx(12.5)


def test_one_bank_per_process() -> None:
    old = DriveBank(1)
    DriveBank(2)
    with pytest.raises(RuntimeError):
        old.step(np.zeros(1, dtype=np.int32))
    with pytest.raises(ValueError):
        DriveBank(65)


def test_vel_replay_matches_numpy_m_method() -> None:
    """The firmware M method equals an independent numpy moving average (eq. 5.28)."""
    t = np.arange(20000) * 50e-6
    counts = np.floor(10 * np.sin(3 * t) * 500 / (2 * np.pi)).astype(np.int64)
    n = 40
    vel, delay, n_opt = vel_replay(VelEstimator("m", 500, 50e-6, n, 90.0), counts)
    assert n_opt == vel_n_opt(500, 50e-6, 90.0) == 237
    ref = (counts[n:] - counts[:-n]) * 2 * np.pi / (500 * n * 50e-6)
    assert np.max(np.abs(vel[n:] - ref)) < 1e-3
    assert delay[n:] == pytest.approx(n / 2 * 50e-6)
    with pytest.raises(ValueError):
        vel_replay(VelEstimator("m", 500, 50e-6, 5000, 90.0), counts)
