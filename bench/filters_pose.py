"""Filters in pose space: on the pose signals (ours) beside the old per-Euler path, same run.

    .venv/bin/python bench/filters_pose.py [--corpus DIR] [--clips a b ...]

Every filter of ``motioncore.filters`` now runs on a motion's pose signals
(``motioncore.pose_signals``: each joint's rotation as the log map about its
mean, the root as heading-frame velocity, height, tilt and turning rate, then
integrated back). The baseline is what the filters did before, computed here
from the same public functions: every Euler channel unwrapped and filtered as
a scalar row (``equalize`` etc. on the bare array), the input's 360° turns
put back.

Each filter is mild (all gains 1 but one small cut), so a good filter keeps
the motion: both clips posed by forward kinematics (``motioncore.pose_quality``,
GUIDE part 2, factor 1):

- novelty: each output pose's RMS joint distance to the nearest input pose,
  in median input steps over the input's cycle spread (median / p99; 0 = the
  input's own poses, about 0.5 = a blend of two real cycles);
- foot slide, root (pelvis) speed and turn rate ratios, output over input
  (turn rate only where the input turns at 5°/s or more);
- ``jumps``: frames where a rotation channel steps by more than 180° and the
  input's does not at that frame (away from gimbal lock, where the file itself
  switches branch): a 360° jump the filter added;
- seconds for the filter call.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motioncore import read_bvh  # noqa: E402
from motioncore.filters import edit_harmonics, equalize, texture_gain  # noqa: E402
from motioncore.pose_quality import pose_clip, pose_figures  # noqa: E402
from motioncore.rotations import joint_rotations, unwrap_rotations  # noqa: E402

DEFAULT_CORPUS = ROOT.parent / "shared" / "corpus"
CLIPS = ("mixamo_walk_in_circle_60fps", "pfnn_NewCaptures10_000_walk", "cmu_12_01_walk")

# (label, the call on a motion or on an array with fps)
FILTERS = (
    ("equalize lct 3-6 Hz x0.5", lambda m, **kw: equalize(m, bands=[(3.0, 6.0, 0.5)], **kw)),
    ("equalize dct >6 Hz x0", lambda m, **kw: equalize(m, bands=[(6.0, 1e3, 0.0)], domain="dct", **kw)),
    ("edit_harmonics k=2 x0.8", lambda m, **kw: edit_harmonics(m, gains={2: 0.8}, **kw)),
    ("texture_gain 0.5", lambda m, **kw: texture_gain(m, gain=0.5, **kw)),
)


def per_euler(motion, call):
    """The old path: Euler channels unwrapped, each row filtered alone, turns put back."""
    x = unwrap_rotations(motion.data, motion.channels)
    return call(x, fps=motion.fps) + (motion.data - x)


def added_jumps(motion, out: np.ndarray) -> int:
    count = 0
    for jr in joint_rotations(motion.channels):
        rows = list(jr.rows)
        clear = np.ones(motion.n_frames - 1, dtype=bool)
        if jr.axes_used == 3:
            mid = np.abs(motion.data[rows[1]])
            clear = (mid[1:] < 75.0) & (mid[:-1] < 75.0)
        jin = np.abs(np.diff(motion.data[rows], axis=-1)) > 180.0
        jout = np.abs(np.diff(out[rows], axis=-1)) > 180.0
        count += int((jout & ~jin & clear[None, :]).sum())
    return count


def figures(x_pose, motion, out: np.ndarray) -> dict[str, float]:
    f = pose_figures(x_pose, pose_clip(motion, out), 1.0)
    nov = np.asarray(f["novelty_rel"])
    return {"nov_med": float(np.median(nov)), "nov_p99": float(np.percentile(nov, 99)),
            "slide": float(f["foot_slide_ratio"]), "speed": float(f["root_speed_ratio"]),
            "turn": float(f["turn_rate_ratio"]), "jumps": added_jumps(motion, out)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--clips", nargs="+", default=CLIPS)
    args = parser.parse_args()
    print("filters in pose space: ours (pose signals) | old (per Euler channel), same run")
    print(f"{'clip':30s} {'filter':26s} {'path':5s} {'novelty med/p99':>16s} {'slide':>6s} "
          f"{'speed':>6s} {'turn':>6s} {'jumps':>5s} {'s':>6s}")
    for name in args.clips:
        path = args.corpus / f"{name}.bvh"
        if not path.is_file():
            print(f"{name}: not in {args.corpus}, skipped")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(path)
        x_pose = pose_clip(motion)
        for label, call in FILTERS:
            for kind, run in (("ours", lambda: call(motion)), ("old", lambda: per_euler(motion, call))):
                t0 = time.perf_counter()
                out = run()
                dt = time.perf_counter() - t0
                f = figures(x_pose, motion, out)
                turn = "—" if not np.isfinite(f["turn"]) else f"{f['turn']:.3f}"
                print(f"{name[:30]:30s} {label:26s} {kind:5s} {f['nov_med']:7.3f}/{f['nov_p99']:7.3f} "
                      f"{f['slide']:6.3f} {f['speed']:6.3f} {turn:>6s} {f['jumps']:5d} {dt:6.2f}")


if __name__ == "__main__":
    main()
