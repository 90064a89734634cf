"""Open retimes shorter than the clip, at the lengths a game asks for (issue 12, D4).

    .venv/bin/python bench/window_lengths.py [--code DIR] [--clips NAME ...] [--yardstick]

An output shorter than a clip that repeats itself (the Mixamo circle walk,
path ``tile``) plays one window of the clip's own frames; a clip of 1.05-1.5
cycles (the Xia runs, ``cycle-splice``) plays its middle frames; longer clips
(CMU, Xia neutral) are LCT blocks. Each cell below is retimed in process with
``method="auto"``, open (the circle at 3.5, 4, 5, 6 s and ×0.4-×0.9, besides
2.5 and 3 s, which are under the factor range and answer 422; the others at
×0.5-×0.9), posed by forward kinematics and scored by
``motioncore.pose_quality`` as the pose bench scores an open cell: pelvis
speed and turn rate ratios (bars: within 3% and 5% of 1; the turn ratio is not
read where the input turns under 5°/s, nor over under a second), ``bars`` (the
larger of the two distances from 1, each over its bar: 1 is on the bar), foot
slide ratio, pose novelty median / p99, and the
frames a window played (from ``report.reason``). ``--yardstick`` also runs
``../shared/yardstick/posemetrics.py`` on each cell (BVH written and read
back) and prints its speed and turn beside ours.

``--code DIR``: every cell is also run by ``DIR/motioncore`` (e.g. ``git archive
main | tar -x -C /tmp/base``), on the row above ours, scored by this tree's
``pose_quality``; the cells failing a bar per tree close the run.

Skips (exit 0, says so) when ``../shared/corpus`` is absent.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from motioncore.pose_quality import pose_clip, pose_figures  # noqa: E402
from loop_lengths import clip_motions, cores_beside  # noqa: E402
from retime_quality_pose import yardstick_figures  # noqa: E402

CIRCLE = "mixamo_walk_in_circle_60fps"
FACTORS = (0.5, 0.6, 0.7, 0.8, 0.9)
# (clip, lengths: ("s", seconds) or ("x", factor))
CELLS = [(CIRCLE, [("s", s) for s in (2.5, 3.0, 3.5, 4.0, 5.0, 6.0)]
          + [("x", f) for f in (0.4,) + FACTORS]),
         ("xia_old_13_000_run", [("x", f) for f in FACTORS]),
         ("xia_angry_13_000_run", [("x", f) for f in FACTORS]),
         ("xia_neutral_01_000_walk", [("x", f) for f in FACTORS]),
         ("cmu_12_01_walk", [("x", f) for f in FACTORS])]
BARS = {"speed": 0.03, "turn": 0.05}


def run_cell(core: ModuleType, motion, spec: tuple[str, float]):
    """(output channels, report) of one open ``auto`` retime by ``core``."""
    kind, value = spec
    kwargs = {"duration_s": value} if kind == "s" else {"factor": value}
    result = core.retime(motion, method="auto", **kwargs)
    return np.asarray(result.data), result.report


def played(report) -> str:
    """The input frames a window played, as the reason names them ("—": not a window)."""
    found = re.search(r"its frames (\d+)…(\d+) played", report.reason)
    if found:
        return f"{found.group(1)}…{found.group(2)}"
    found = re.search(r"its frames (\d+)…(\d+) at its own rate", report.reason) or re.search(
        r"its middle (\d+) frames", report.reason)
    if found and found.lastindex == 2:
        return f"{found.group(1)}…{found.group(2)}"
    return f"middle {found.group(1)}" if found else "—"


def failing(figures: dict[str, float]) -> list[str]:
    return [f"{key} {figures[key]:.3f}" for key, bar in BARS.items()
            if math.isfinite(figures[key]) and abs(figures[key] - 1.0) > bar]


def bar_use(figures: dict[str, float]) -> float:
    """The larger of |speed − 1| and |turn − 1|, each over its bar (1: on the bar)."""
    return max(abs(figures[key] - 1.0) / bar if math.isfinite(figures[key]) else 0.0
               for key, bar in BARS.items())


def _f(v: float) -> str:
    return f"{'—':>6s}" if not math.isfinite(v) else f"{v:6.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--code", help="another checkout whose motioncore runs each cell too (a baseline)")
    parser.add_argument("--clips", nargs="*", help="clip names (default: the five above)")
    parser.add_argument("--yardstick", action="store_true", help="also run ../shared/yardstick/posemetrics.py")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"skipped: no corpus at {CORPUS}")
        return
    cores = cores_beside(args.code)
    fails: dict[str, list[str]] = {tag: [] for tag in cores}
    for name, specs in CELLS:
        if args.clips and name not in args.clips:
            continue
        motion, own = clip_motions(name, cores)
        x = pose_clip(motion)
        print(f"\n== {name}: {motion.n_frames} frames at {motion.fps:.4g} fps ({motion.n_frames / motion.fps:.2f} s)")
        print(f"  {'tree':4s} {'cell':>6s} {'×':>5s} {'path':13s} {'played':>11s} {'speed':>6s} {'turn':>6s} "
              f"{'bars':>6s} {'slide':>6s} {'novmed':>6s} {'novp99':>6s}" + ("  yardstick speed / turn" if args.yardstick else "") + "  fails")
        for spec in specs:
            cell = f"{spec[1]:g} s" if spec[0] == "s" else f"×{spec[1]:g}"
            for tag, core in cores.items():
                try:
                    y, report = run_cell(core, own[tag], spec)
                except Exception as exc:  # a ParameterError: the answer is a 422, say so
                    print(f"  {tag:4s} {cell:>6s} refused: {type(exc).__name__}: {exc}")
                    continue
                factor = y.shape[1] / motion.n_frames
                fig = pose_figures(x, pose_clip(motion, y), factor)
                nov = np.asarray(fig["novelty_rel"], dtype=np.float64)
                figures = {"speed": float(fig["root_speed_ratio"]), "turn": float(fig["turn_rate_ratio"])}
                yard = ""
                if args.yardstick:
                    theirs = yardstick_figures(motion, y, loop=False)
                    yard = (f"  {theirs['speed']:.3f} / {theirs['turn']:.3f}" if isinstance(theirs, dict)
                            else f"  yardstick failed: {theirs}")
                bad = failing(figures)
                if bad:
                    fails[tag].append(f"{name} {cell}: {', '.join(bad)}")
                print(f"  {tag:4s} {cell:>6s} {factor:5.2f} {report.path:13s} {played(report):>11s} "
                      f"{_f(figures['speed'])} {_f(figures['turn'])} {_f(bar_use(figures))} "
                      f"{_f(float(fig['foot_slide_ratio']))} {_f(float(np.median(nov)))} "
                      f"{_f(float(np.percentile(nov, 99)))}{yard}  {', '.join(bad) or 'ok'}")
    print("\n== open bars: speed within 3% of 1, turn within 5% (read where the input turns ≥ 5°/s)")
    for tag, rows in fails.items():
        print(f"  {tag}: {len(rows)} cells fail")
        for r in rows:
            print(f"    {r}")


if __name__ == "__main__":
    main()
