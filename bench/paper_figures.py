"""Reproduce the paper's retiming figures (§5.1.3) as PNGs in docs/figures/.

- ``fig7_autocorrelation.png`` — a near-periodic motion path and its windowed
  circular autocorrelation (Fig. 7): the fundamental is the distance between
  consecutive maxima;
- ``fig8_sine_x2.png`` — a sine whose start and end do not match, retimed ×2
  by LCT dilation (Fig. 8);
- ``fig10_pendulum_x2.png`` — a pendulum with friction (amplitude decaying
  quadratically), ×2: the oscillation is replicated, the decay kept (Fig. 10);
- ``fig11_left_upper_arm_x2.png`` — the left upper arm of a captured walk
  (corpus ``cmu_12_01_walk.bvh``, joint ``LeftArm``), ×2 (Fig. 11).

As in the paper, the detected fundamental cycle is drawn as a grey band over
the original signal (top); the retimed signal is below it.

Run:  .venv/bin/python bench/paper_figures.py [--out docs/figures] [--corpus DIR]
Needs matplotlib (the ``figures`` extra).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from motioncore import detect_cycles, read_bvh, retime, unwrap_rotations

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CORPUS = Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus"))
FPS = 120.0


def _pair_figure(plt, x: np.ndarray, y: np.ndarray, fps: float, period_frames: float,
                 title: str, ylabel: str, path: Path) -> None:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True)
    t_x = np.arange(x.size) / fps
    t_y = np.arange(y.size) / fps
    start = (x.size - period_frames) / 2.0  # the middle cycle
    top.axvspan(start / fps, (start + period_frames) / fps, color="0.85", zorder=0,
                label=f"detected cycle {period_frames:.1f} frames ({period_frames / fps:.2f} s)")
    top.plot(t_x, x, color="k", lw=1.2)
    top.set_title(f"{title}: original ({x.size} frames)")
    top.set_ylabel(ylabel)
    top.legend(loc="upper right", fontsize=8, frameon=False)
    bottom.plot(t_y, y, color="tab:blue", lw=1.2)
    bottom.set_title(f"retimed ×{y.size / x.size:g} by LCT dilation ({y.size} frames)")
    bottom.set_ylabel(ylabel)
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.mkdir(parents=True, exist_ok=True)
    written = []

    # Fig. 8: a sine with a fixed, non-integer period whose ends do not match.
    period = 61.7
    t = np.arange(400)
    sine = np.sin(2 * np.pi * t / period + 0.4)
    result = retime(sine, fps=FPS, factor=2.0, method="lct")
    p = args.out / "fig8_sine_x2.png"
    _pair_figure(plt, sine, result.data[0], FPS, result.report.period_frames,
                 "Fig. 8 — sine", "value", p)
    written.append((p, result.report))

    # Fig. 10: a pendulum with friction, amplitude decaying quadratically.
    t = np.arange(720)
    pendulum = 30.0 * (1.0 - t / 900.0) ** 2 * np.cos(2 * np.pi * t / 52.3)
    result = retime(pendulum, fps=FPS, factor=2.0, method="lct")
    p = args.out / "fig10_pendulum_x2.png"
    _pair_figure(plt, pendulum, result.data[0], FPS, result.report.period_frames,
                 "Fig. 10 — pendulum with friction", "angle (°)", p)
    written.append((p, result.report))

    # Fig. 11 and Fig. 7: the left upper arm of a captured walk.
    walk = args.corpus / "cmu_12_01_walk.bvh"
    if walk.is_file():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(walk)
        continuous = unwrap_rotations(motion.data, motion.channels)
        rows = [i for i, c in enumerate(motion.channels) if c.startswith("LeftArm.")
                and c.endswith("rotation")]
        row = max(rows, key=lambda i: continuous[i].var())
        result = retime(motion, factor=2.0)
        out = unwrap_rotations(result.data, motion.channels)[row]
        out += 360.0 * np.round((continuous[row, 0] - out[0]) / 360.0)
        p = args.out / "fig11_left_upper_arm_x2.png"
        _pair_figure(plt, continuous[row], out, motion.fps, result.report.period_frames,
                     f"Fig. 11 — {motion.channels[row]} (cmu_12_01_walk)", "angle (°)", p)
        written.append((p, result.report))

        analysis = detect_cycles(motion, track=False)
        signal, fps = continuous[row], motion.fps
        label = f"{motion.channels[row]} (cmu_12_01_walk)"
    else:
        print(f"corpus not found at {args.corpus}: Fig. 11 skipped, Fig. 7 uses a synthetic path")
        rng = np.random.default_rng(3)
        t = np.arange(600)
        signal = (np.sin(2 * np.pi * t / 97.3) + 0.4 * np.sin(4 * np.pi * t / 97.3 + 1.0)
                  + 0.05 * rng.standard_normal(t.size))
        analysis = detect_cycles(signal, fps=FPS, track=False)
        fps, label = FPS, "synthetic near-periodic path"

    period_frames = analysis.period_frames
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.2))
    t_s = np.arange(signal.size) / fps
    start = (signal.size - period_frames) / 2.0
    top.axvspan(start / fps, (start + period_frames) / fps, color="0.85", zorder=0)
    top.plot(t_s, signal, color="k", lw=1.2)
    top.set_title(f"Fig. 7 (a) — {label}")
    top.set_xlabel("time (s)")
    lags = analysis.lags_frames
    keep = lags <= signal.size * 0.75
    bottom.plot(lags[keep] / fps, analysis.autocorrelation[keep], color="tab:blue", lw=1.2)
    for k in range(1, int(lags[keep][-1] // period_frames) + 1):
        bottom.axvline(k * period_frames / fps, color="0.6", ls="--", lw=0.8)
    bottom.set_title(f"(b) windowed autocorrelation (whole skeleton): cycle "
                     f"{period_frames:.1f} frames = {analysis.period_s:.2f} s, "
                     f"confidence {analysis.confidence:.2f}", fontsize=10)
    bottom.set_xlabel("lag (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    p = args.out / "fig7_autocorrelation.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.insert(0, (p, None))

    for path, report in written:
        extra = ""
        if report is not None:
            q = report.quality
            extra = (f"  method {report.method}, period {report.period_frames:.2f} frames, "
                     f"jump ratio max {q.jump_ratio['max']:.3f}, period change median "
                     f"{q.period_change['median']:+.4f}")
        print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
