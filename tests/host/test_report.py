"""acceldrive.report: the one report-folder writer (report.md, summary.json, figures, logs/)."""

from __future__ import annotations

import json

import can
import numpy as np
import pytest

from acceldrive.protocol import PROTOCOL
from acceldrive.report import Report, ReportError


def test_report_folder_has_tables_merits_figures_and_metadata(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    with Report(tmp_path, "stage 2, touching motion", rig="bilateral", rate_hz=1000, duration_s=1.0) as rep:
        rep.section("Touching motion")
        rep.table("Contact", ["rate [Hz]", "max |x_m - x_s| [mm]", "stable"], [[1000, 0.41234567, True],
                                                                              [2000, float("nan"), False]], key="touch")
        rep.merit("force_sum_max_N", 0.013)
        rep.plot("position.png", t, {"master": np.sin(t), "slave": np.cos(t)}, "position [m]")
        log = rep.log_path("sim.blf")
        rep.data["runs"] = {"a": {"x": np.float64(1.5), "v": np.arange(3)}}
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "ok" and s["exit_code"] == 0 and s["error"] is None
    assert s["meta"] == {"rig": "bilateral", "rate_hz": 1000, "duration_s": 1.0}
    assert s["versions"]["protocol"] == "%d.%d" % PROTOCOL.version and s["versions"]["python-can"] == can.__version__
    assert s["tables"]["touch"]["rows"][0] == [1000, 0.41234567, True]  # exact in JSON
    assert s["tables"]["touch"]["rows"][1][1] is None  # nan -> null
    assert s["merits"] == {"force_sum_max_N": 0.013}
    assert s["figures"] == ["position.png"] and s["logs"] == ["logs/sim.blf"]
    assert s["runs"]["a"] == {"x": 1.5, "v": [0, 1, 2]}
    assert s["wall_s"] >= 0.0 and s["cpu_s"] >= 0.0
    assert log == tmp_path / "logs" / "sim.blf" and log.parent.is_dir()
    md = (tmp_path / "report.md").read_text()
    assert md.startswith("# stage 2, touching motion\n\nrig bilateral, rate_hz 1000, duration_s 1\n")
    assert "| 1000 | 0.4123 | True |" in md and "| 2000 | n/a | False |" in md
    assert "| force_sum_max_N | 0.013 |" in md and "[position.png](position.png)" in md and "logs/sim.blf" in md
    assert (tmp_path / "position.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failing_run_still_writes_its_report_with_the_error(tmp_path):
    with pytest.raises(RuntimeError, match="drive 3 lost"):
        with Report(tmp_path, "broken run") as rep:
            rep.merit("cycles", 12)
            raise RuntimeError("drive 3 lost")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "error" and s["exit_code"] == 1 and s["error"] == "RuntimeError: drive 3 lost"
    assert s["merits"] == {"cycles": 12}
    assert "status 'error'" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("call, match", [
    (lambda r: r.table("T", ["a", "b"], [[1]]), "row 0: 1 cells for 2 columns"),
    (lambda r: r.plot("../x.png", np.zeros(2), {}, "y"), "plain file name"),
    (lambda r: r.plot("x.jpg", np.zeros(2), {}, "y"), "must end in one of"),
    (lambda r: r.plot("x.png", np.zeros(3), {"a": np.zeros(2)}, "y"), "series 'a' has shape"),
    (lambda r: r.log_path("sub/x.blf"), "plain file name"),
    (lambda r: r.tap(can.Bus(interface="virtual", channel="rep-bad"), "x.nosuchformat"), "bus log 'x.nosuchformat'"),
])
def test_bad_requests_are_refused_by_name(tmp_path, call, match):
    rep = Report(tmp_path, "bad input")
    with pytest.raises(ReportError, match=match):
        call(rep)


def test_data_may_not_overwrite_the_summary_keys(tmp_path):
    rep = Report(tmp_path, "clash")
    rep.data["status"] = "fine"
    with pytest.raises(ReportError, match="clash with the summary's own keys"):
        rep.finish()


def test_tapped_bus_logs_every_frame_sent_and_received(tmp_path):
    ch = f"rep-tap-{id(tmp_path)}"
    host = can.Bus(interface="virtual", channel=ch)
    other = can.Bus(interface="virtual", channel=ch)
    try:
        rep = Report(tmp_path, "tap")
        bus = rep.tap(host, "main.blf")
        for k in range(5):
            bus.send(PROTOCOL.make_sync(k, 1000 * k, fd_bus=True))
        for k in range(3):
            other.send(PROTOCOL.make_command(k + 1, "Enable"))
        got = [bus.recv(timeout=1.0) for _ in range(3)]
        assert all(m is not None for m in got)
        rep.finish()
    finally:
        host.shutdown()
        other.shutdown()
    frames = list(can.LogReader(str(tmp_path / "logs" / "main.blf")))
    assert len(frames) == 8 and bus.frames == 8
    names = [PROTOCOL.decode_frame(m).name for m in frames]
    assert names.count("Sync") == 5 and names.count("Command") == 3
    assert sum(not m.is_rx for m in frames) == 5


def test_a_report_folder_that_cannot_be_made_is_named(tmp_path):
    f = tmp_path / "taken"
    f.write_text("a file, not a folder")
    with pytest.raises(ReportError, match="report folder .*taken: cannot create it"):
        Report(f, "x")
