"""PNG figures of a run (matplotlib, Agg backend: no display needed). The mp4 is video.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def flywheel_figures(runs: dict[str, dict[str, Any]], spec, out_dir: Path) -> list[Path]:
    """runs: label -> {"trace": arrays, "metrics": {...}, "dt_s": float}. Returns written files."""
    plt = _plt()
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.2 * len(runs)), sharex=True, squeeze=False)
    for ax, (label, r) in zip(axes[:, 0], runs.items()):
        tr = r["trace"]
        t = tr["t_s"]
        _, omega_cmd, _ = spec.command(t)
        ax.plot(t, tr["vel_rad_s"][:, 0], lw=0.8, label="wheel speed (pybullet)")
        ax.plot(t, tr["drive_vel_rad_s"][:, 0], lw=0.5, alpha=0.6, label="drive estimate")
        ax.plot(t, omega_cmd, "k--", lw=0.8, label="command")
        ax.set_ylabel("rad/s")
        ax.set_title(label, fontsize=9, loc="left")
        ax.axvspan(spec.disturbance_start_s, spec.disturbance_start_s + spec.disturbance_duration_s, color="r", alpha=0.08)
    axes[0, 0].legend(fontsize=7, loc="lower right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    f = out_dir / "velocity.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)

    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for label, r in runs.items():
        tr = r["trace"]
        t = tr["t_s"]
        _, omega_cmd, _ = spec.command(t)
        axes[0].plot(t, tr["vel_rad_s"][:, 0] - omega_cmd, lw=0.7, label=label)
        axes[1].plot(t, tr["cur_A"][:, 0], lw=0.5, label=label)
    axes[0].set_ylabel("velocity error [rad/s]")
    axes[0].set_ylim(-3, 3)
    axes[1].set_ylabel("applied current [A]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    f = out_dir / "error_current.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)

    fig, ax = plt.subplots(figsize=(9, 4))
    for label, r in runs.items():
        tr = r["trace"]
        if "fast_cur_A" not in tr:
            continue
        cur = tr["fast_cur_A"][:, 0]
        dt = r["dt_s"]
        tf = (np.arange(cur.size) + 1) * dt
        w0, w1 = spec.hf_window_s
        seg = cur[(tf >= w0) & (tf < w1)]
        if seg.size < 100:
            continue
        seg = seg - seg.mean()
        amp = np.abs(np.fft.rfft(seg * np.hanning(seg.size))) * 2 / (0.5 * seg.size)
        freqs = np.fft.rfftfreq(seg.size, dt)
        ax.semilogy(freqs[1:], amp[1:] + 1e-9, lw=0.6, label=label)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("current amplitude [A]")
    ax.set_title(f"applied current during the hold ({spec.hf_window_s[0]:g}-{spec.hf_window_s[1]:g} s): "
                 "the seed's audible noise", fontsize=9)
    ax.set_xlim(0, 2500)
    ax.legend(fontsize=7)
    fig.tight_layout()
    f = out_dir / "current_spectrum.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    files.append(f)
    return files


def time_series(path: Path, t: np.ndarray, series: dict[str, np.ndarray], ylabel: str, title: str = "") -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for label, y in series.items():
        ax.plot(t, y, lw=0.8, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
