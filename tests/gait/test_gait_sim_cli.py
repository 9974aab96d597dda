"""`acceldrive gait walk --sim`: refusals (exit code 2, reason on stderr) and a short walk's figures."""

import json

import pytest

from acceldrive.cli import main


def test_gait_walk_refuses_without_sim_or_with_no_steps(capsys):
    assert main(["gait", "walk"]) == 2
    assert "only --sim" in capsys.readouterr().err
    assert main(["gait", "walk", "--sim", "--steps", "0"]) == 2
    err = capsys.readouterr().err
    assert "refused" in err and "--steps must be >= 1" in err
    assert main(["gait", "walk", "--sim", "--stride-m", "0.5"]) == 2  # beyond stride_max 0.25 m
    assert "outside the reach" in capsys.readouterr().err
    assert main(["gait", "walk", "--sim", "--rig", "no_such_rig"]) == 2
    assert "rig 'no_such_rig'" in capsys.readouterr().err
    assert main(["gait", "walk", "--sim", "--obstacle-at-s", "8", "--obstacle-safety-m", "-0.01"]) == 2
    assert "obstacle_safety_m" in capsys.readouterr().err


def test_gait_walk_sim_one_step_prints_and_writes_figures(capsys, tmp_path):
    pytest.importorskip("pybullet")
    out_json = tmp_path / "walk.json"
    assert main(["gait", "walk", "--sim", "--steps", "1", "--stand-s", "0.5", "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "steps landed             1" in out and "stand COG err max / rms" in out
    d = json.loads(out_json.read_text())
    assert d["fell"] is False and d["steps"] == 1
    assert d["stand_cog_err_max_m"] < 0.005  # m
    assert d["min_trunk_height_m"] > 0.75  # m, trunk COG


def test_gait_walk_refuses_the_spanner_crossing_beyond_the_legs_reach(capsys):
    pytest.importorskip("pybullet")
    # the default gait's crossing of Table 2.3's spanner (each foot 0.380 m, the 0.24 m sole plus margins) has
    # no posture at h_g 0.53 m: with that gait given on the command line (no switch to a crossing gait) it is
    # refused before the robot moves (it used to fall in the crossing step); without it the walk switches
    # (tests/gait/test_gait_sim_walk.py::test_sim_spanner_is_stepped_over_with_no_foot_touching_it)
    assert main(["gait", "walk", "--sim", "--obstacle-at-s", "8.0", "--t-double-s", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "each foot crosses 0.380 m" in err and "beyond the legs' reach at t = 16.5" in err
