"""Bus-load calculator: frame bit lengths against hand-derived worst cases, and the CLI's exit codes."""

from __future__ import annotations

import pytest

from acceldrive.cli import main
from acceldrive.protocol import busload as bl


def test_free_bits_give_the_textbook_stuffing_bound():
    # With every stuffed bit free the DP must equal floor((g - 1) / 4) (Davis et al.)
    for n in range(9):
        g = 34 + 8 * n + 0
        assert sum(bl._max_stuff_bits([None] * g, g)) == (g - 1) // 4


def test_classic_frame_not_longer_than_textbook_and_close_to_it():
    for n in range(9):
        t = bl.classic_frame_bits(0x155, n).nominal_bits
        # the 19 known header bits can remove at most the 5 stuff bits they could hold
        assert bl.textbook_classic_bits(n) - 5 <= t <= bl.textbook_classic_bits(n)
        free = 34 + 8 * n
        assert free + sum(bl._max_stuff_bits([None] * free, free)) + 13 == bl.textbook_classic_bits(n)
    assert bl.textbook_classic_bits(8) == 135


def test_known_identifier_bits_limit_stuffing():
    # id 0x000 with DLC 0: 19 equal known bits; runs of four between stuff bits need alternating data
    head = [0] + [0] * 11 + [0, 0, 0] + [0, 0, 0, 0]
    nom, _ = bl._max_stuff_bits(head, len(head))
    assert nom == 3  # 19 equal bits: stuff after bits 5, 10, 15 (the opposite stuff bit breaks the run)


def test_fd_frame_fields():
    ft = bl.fd_frame_bits(0x140, 16)
    # nominal: 17 arbitration bits + their stuffing + 13 tail bits
    assert 30 <= ft.nominal_bits <= 34
    # data: ESI+DLC 5 + 128 data + <=33 dynamic stuff + 4 stuff count + 17 CRC + 6 fixed stuff
    assert 5 + 128 + 4 + 17 + 6 <= ft.data_bits <= 5 + 128 + 33 + 4 + 17 + 6
    assert bl.fd_frame_bits(0x140, 20).data_bits - bl.fd_frame_bits(0x140, 16).data_bits >= 32 + 4 + 1


def test_dlc_rounding():
    assert bl.fd_dlc(14) == 10 and bl.FD_DLC_LENGTHS[bl.fd_dlc(14)] == 16
    with pytest.raises(ValueError):
        bl.fd_dlc(65)


def test_loads_grow_with_joints_and_classic_cannot_carry_six():
    loads = [bl.cycle_load(bl.BusConfig(fd=True, joints=j))[2] for j in (1, 6, 12)]
    assert loads == sorted(loads)
    assert bl.cycle_load(bl.BusConfig(fd=False, joints=6))[2] > 1.0


def test_cli_exit_codes(capsys):
    assert main(["protocol", "busload", "--bus", "fd", "--joints", "6"]) == 0
    assert main(["protocol", "busload", "--bus", "classic", "--joints", "6"]) == 1
    out = capsys.readouterr()
    assert "DOES NOT FIT" in out.out
    assert main(["protocol", "busload", "--bus", "fd", "--joints", "6", "--max-load", "10"]) == 1
    assert main(["protocol", "busload", "--joints", "40"]) == 2


def test_sensor_boards_add_one_frame_each_per_cycle():
    base_rows, base_us, _ = bl.cycle_load(bl.BusConfig(fd=True, joints=10))
    rows, busy_us, load = bl.cycle_load(bl.BusConfig(fd=True, joints=10, force_sensors=2, imus=1))
    by = {r.message: r for r in rows}
    assert by["SensForce"].frames_per_cycle == 2 and by["SensImu"].frames_per_cycle == 1
    one = bl.frame_time_s(0x174, 8, True, 1e6, 5e6) * 1e6
    assert busy_us - base_us == pytest.approx(by["SensForce"].time_us + by["SensImu"].time_us)
    assert 3 * one * 0.95 <= busy_us - base_us <= 3 * one * 1.05  # three 8-byte FD frames
    # the 10-DOF biped with two soles and a trunk IMU does not fit 1 ms at 1/5 Mbit/s worst case
    assert load > 1.0
    _, _, load8 = bl.cycle_load(bl.BusConfig(fd=True, data_bps=8e6, joints=10, force_sensors=2, imus=1))
    assert load8 < 0.85


def test_busload_cli_refuses_sensor_nodes_as_joints(capsys):
    assert main(["protocol", "busload", "--joints", "20"]) == 2
    assert "20..31 are sensor boards" in capsys.readouterr().err
    assert main(["protocol", "busload", "--joints", "4", "--force-sensors", "13"]) == 2
