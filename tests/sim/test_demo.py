"""`acceldrive demo --quick` writes its report folder: table, summary, figures and readable bus logs."""

from __future__ import annotations

import json

import can

from acceldrive.cli import main


def test_demo_quick_writes_the_report(tmp_path, capsys):
    assert main(["demo", "--quick", "--no-progress", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    runs = summary["runs"]
    for key in ("M_G20", "S_G20", "M_G50", "S_G50"):
        m = runs[key]["metrics"]
        assert m["stable"] and m["vel_err_rms_rad_s"] < 1.0  # rad/s, tracking the 40 rad/s ramp and hold
        assert runs[key]["sim"]["host_timeouts"] == 0
    assert abs(runs["bilateral"]["metrics"]["force_sum_Nm"]) < 0.02  # N m: action = reaction at the post
    for name in ("velocity.png", "error_current.png", "current_spectrum.png", "bilateral_position.png",
                 "bilateral_force.png", "force_sensing.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 1000, name
    log = tmp_path / runs["S_G50"]["metrics"]["log"]
    frames = sum(1 for _ in can.LogReader(str(log)))
    assert frames == runs["S_G50"]["sim"]["bus"]["frames"]
    assert "acceldrive demo: wrote" in capsys.readouterr().out
