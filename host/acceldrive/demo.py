"""`acceldrive demo` (= `make demo`): the main job, no hardware, no arguments.

Runs the seed's flywheel experiment (thesis 5.9.1) against the hardware-in-the-
loop simulator: a host PD law (k_p = 20 1/s^2, k_v = 10 1/s) closes the loop
over the emulated CAN-FD bus to the real drive firmware core (acceleration
reference in, disturbance observer and velocity estimator in the drive),
velocity ramp 0 -> 40 rad/s in 5 s then hold, 0.2 N m disturbance for 0.5 s
at 7 s. It compares the M method and the S-method at G_v = G_dis = 20 and
50 rad/s (``--sweep`` adds higher cutoffs until each method turns unstable).

The host here is the simulator's minimal host (acceldrive.sim.minihost): it
talks to the drives only through python-can frames.

Then a short bilateral run (the pair of Table 3.1: the operator pushes the
master, the slave meets its post) and the force-sensing comparison of 5.9.2
(reaction-torque estimate with an 8100 pulse/rev encoder under S and M, and
M with 81000 pulses/rev).

Writes a report folder (default build/demo/): report.md (tables), summary.json
(figures of merit and each run's simulator summary), velocity.png,
error_current.png, current_spectrum.png, bilateral_position.png,
bilateral_force.png, force_sensing.png and the bus log of every run
(logs/*.blf, or candump .log with --log-format log).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "build" / "demo"


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def run(args: argparse.Namespace) -> int:
    from acceldrive.sim.experiments import FlywheelSpec, run_flywheel
    from acceldrive.sim.plots import flywheel_figures
    from acceldrive.sim.rig import load_rig

    out: Path = args.out
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    rig = load_rig("flywheel")
    spec = FlywheelSpec.from_rig(rig)
    if args.quick:
        spec = FlywheelSpec.from_rig(rig, ramp_s=0.5, disturbance_start_s=1.2, disturbance_duration_s=0.2,
                                     duration_s=1.6)
    cases = [("M", 20.0), ("S", 20.0), ("M", 50.0), ("S", 50.0)]
    results: dict[str, dict] = {}
    written_logs: list[Path] = []
    runs_for_plot: dict[str, dict] = {}
    t_start = time.perf_counter()
    print(f"acceldrive demo: flywheel of thesis Table 5.1, experiment 5.9.1 ({spec.duration_s:g} s per run), "
          f"report in {out}")

    def one(method: str, g: float) -> dict:
        label = f"{method} method, G_v = G_dis = {g:g} rad/s"
        log = logs / f"flywheel_{method}_G{g:g}.{args.log_format}"
        written_logs.append(log)
        t0 = time.perf_counter()
        metrics, res = run_flywheel(method, g, spec, rig=rig, record_path=log, progress=not args.no_progress)
        metrics.update({"method": method, "G_rad_s": g, "log": str(log.relative_to(out)),
                        "wall_s": round(time.perf_counter() - t0, 2)})
        s = res.summary
        print(f"  {label:<36} vel err rms {_fmt(metrics['vel_err_rms_rad_s'])} rad/s, "
              f"recovery max {_fmt(metrics['dist_err_max_rad_s'])} rad/s, "
              f"current >50 Hz {_fmt(metrics.get('cur_hf_rms_A'))} A rms, stable {metrics['stable']}, "
              f"bus load {100 * s['bus']['load']:.1f} %, {metrics['wall_s']} s")
        results[f"{method}_G{g:g}"] = {"metrics": metrics, "sim": s}
        runs_for_plot[label] = {"trace": res.trace, "metrics": metrics, "dt_s": rig.physics.dt_s}
        return metrics

    for method, g in cases:
        one(method, g)
    if args.sweep:
        for method in ("M", "S"):
            g = 100.0
            while g <= 3200.0:
                if not one(method, g)["stable"]:
                    break
                g *= 2
    figures = flywheel_figures(runs_for_plot, spec, out)

    # short bilateral run (thesis chapter 3, Table 3.1) and force sensing (thesis 5.9.2)
    from acceldrive.sim.experiments import run_bilateral, run_force_sensing
    from acceldrive.sim.plots import time_series

    written_logs.append(logs / f"bilateral.{args.log_format}")
    bil_m, bil = run_bilateral(2.0, record_path=written_logs[-1])
    t = bil.trace["t_s"]
    figures.append(time_series(out / "bilateral_position.png", t,
                               {"master": bil.trace["pos_rad"][:, 0], "slave": bil.trace["pos_rad"][:, 1]},
                               "joint angle [rad]", "bilateral pair: operator pushes the master, the slave meets its post"))
    reac = -bil.trace["drive_tau_reac_Nm"] * 33.0
    figures.append(time_series(out / "bilateral_force.png", t, {"master F_ext": reac[:, 0], "slave F_ext": reac[:, 1],
                                                                "sum": reac[:, 0] + reac[:, 1]},
                               "external torque estimate [N m]", "action = reaction: F_master + F_slave -> 0"))
    print(f"  bilateral (2 s): position error max {bil_m['position_error_max_rad']:.4f} rad, slave stops at "
          f"{bil_m['slave_final_rad']:.3f} rad, forces {bil_m['force_master_Nm']:.3f} / {bil_m['force_slave_Nm']:.3f} N m "
          f"(sum {bil_m['force_sum_Nm']:.4f})")
    fs_rows = []
    fs_series = {}
    for method, ppr in (("S", 8100), ("M", 8100), ("M", 81000)):
        r = run_force_sensing(method, ppr)
        tr = r.pop("trace")
        fs_series[f"{method} method, {ppr} pulses/rev"] = tr["drive_tau_reac_Nm"][:, 1] * 33.0
        fs_t = tr["t_s"]
        fs_rows.append(r)
        print(f"  force sensing {method} {ppr:>6} pulses/rev: reaction noise in motion {1000 * r['reac_noise_moving_Nm']:.2f} mN m, "
              f"pressing {r['reac_mean_pressing_Nm']:.3f} N m (applied {r['applied_pressing_Nm']:.3f})")
    figures.append(time_series(out / "force_sensing.png", fs_t, fs_series, "reaction torque estimate [N m]",
                               "5.9.2: slave arm moved into its post, reaction torque estimate by velocity method"))
    results["bilateral"] = {"metrics": bil_m, "sim": bil.summary}
    results["force_sensing"] = {"runs": fs_rows}
    summary = {"experiment": "thesis 5.9.1 flywheel, PD with disturbance observer; bilateral pair; 5.9.2 force sensing",
               "spec": spec.__dict__, "rig": str(rig.toml_path.relative_to(ROOT)),
               "runs": results, "figures": [f.name for f in figures],
               "wall_s": round(time.perf_counter() - t_start, 1)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    lines = ["# acceldrive demo: flywheel, thesis 5.9.1", "",
             f"Host PD over the emulated CAN-FD bus (k_p = {spec.kp_1_s2:g} 1/s^2, k_v = {spec.kv_1_s:g} 1/s), "
             f"ramp 0 -> {spec.vel_target_rad_s:g} rad/s in {spec.ramp_s:g} s, "
             f"{spec.disturbance_Nm:g} N m for {spec.disturbance_duration_s:g} s at {spec.disturbance_start_s:g} s.",
             "Errors from the simulated wheel speed (ground truth); current content above 50 Hz during the hold.", "",
             "| method | G_v = G_dis [rad/s] | vel err rms [rad/s] | vel err max [rad/s] | recovery max [rad/s] "
             "| current >50 Hz rms [A] | peak [Hz] | stable |", "|---|---|---|---|---|---|---|---|"]
    for key, r in results.items():
        if "metrics" not in r or key == "bilateral":
            continue
        m = r["metrics"]
        lines.append(f"| {m['method']} | {m['G_rad_s']:g} | {_fmt(m['vel_err_rms_rad_s'])} | {_fmt(m['vel_err_max_rad_s'])} "
                     f"| {_fmt(m['dist_err_max_rad_s'])} | {_fmt(m.get('cur_hf_rms_A'))} | {_fmt(m.get('cur_hf_peak_hz'))} "
                     f"| {m['stable']} |")
    lines += ["", "## Bilateral pair (Table 3.1), 2 s", "",
              f"Position error max {bil_m['position_error_max_rad']:.4f} rad; the slave stops at its post at "
              f"{bil_m['slave_final_rad']:.3f} rad, the master at {bil_m['master_final_rad']:.3f} rad; external torques "
              f"{bil_m['force_master_Nm']:.3f} and {bil_m['force_slave_Nm']:.3f} N m (sum {bil_m['force_sum_Nm']:.4f}).", "",
              "## Force sensing (thesis 5.9.2): reaction torque estimate, slave arm moved into its post", "",
              "| method | pulses/rev | noise in motion [mN m] | pressing [N m] | applied [N m] |", "|---|---|---|---|---|"]
    for r in fs_rows:
        lines.append(f"| {r['method']} | {r['pulses_per_rev']} | {1000 * r['reac_noise_moving_Nm']:.2f} | "
                     f"{r['reac_mean_pressing_Nm']:.3f} | {r['applied_pressing_Nm']:.3f} |")
    lines += ["", "Figures: " + ", ".join(f.name for f in figures), "Bus logs: logs/ (python-can reads them)", ""]
    (out / "report.md").write_text("\n".join(lines))
    n_logs = len(written_logs)
    print(f"acceldrive demo: wrote {out / 'report.md'}, summary.json, {len(figures)} figures, "
          f"{n_logs} bus logs in {summary['wall_s']} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: flywheel experiment against the simulator, no hardware",
                       description=__doc__.split("\n\n")[1] if __doc__ else None,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"report folder (default {DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true", help="1.6 s flywheel runs instead of 10 s (a smoke test)")
    p.add_argument("--sweep", action="store_true", help="also raise G_v = G_dis from 100 rad/s until unstable")
    p.add_argument("--log-format", choices=("blf", "log"), default="blf", help="bus log format (default blf)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="acceldrive")
    register(parser.add_subparsers())
    ns = parser.parse_args(["demo", *sys.argv[1:]])
    sys.exit(ns.func(ns))
