"""How a retime turns, under each reading of "turning" (issue 12's turn-rate cells).

    .venv/bin/python bench/turn_readings.py                  # needs ../shared/corpus
    .venv/bin/python bench/turn_readings.py --code DIR       # beside another checkout's motioncore
                                                             # (git archive <rev> motioncore | tar -x -C DIR)

A clip of 1.2 strides (the Xia angry run) or a compression that shows part of
a clip (the circle walk x0.5) reads differently by how its turning is read.
Per clip and factor, open, input and output, in deg/s (the ratio, output over
input, in brackets):

- yardstick: the mean |change| of the hips' heading smoothed over 1 s
  (GUIDE; ``pose_quality.turn_rate``, as ``../shared/yardstick`` reads it);
- root net, hips net: the heading's change from the first frame to the last,
  per second (the root's twist about +Y, what a game applies; the hips'
  left-right axis, the GUIDE's heading);
- per stride: the root's turning averaged over every whole stride window
  the clip holds;
- path: how fast the pelvis's whole-stride travel direction turns (the slope
  of the direction of p(t + stride) − p(t)): the path's turning, free of the
  hips' sway within a stride.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CORPUS = ROOT.parent / "shared" / "corpus"

from motioncore import Motion, read_bvh  # noqa: E402
from motioncore.kinematics import heading, hip_joints  # noqa: E402
from motioncore.pose_quality import pose_clip, turn_rate  # noqa: E402
from motioncore.pose_signals import _heading, quat_from_euler, to_pose_signals  # noqa: E402

# (clip, factor, stride in frames): the circle walk's from its report ("5.01 strides
# of 75.01"; its period_frames is the 376-frame phrase), the Xia runs' period_frames
CELLS = (("mixamo_walk_in_circle_60fps", 0.5, 75), ("mixamo_walk_in_circle_60fps", 2.0, 75),
         ("mixamo_walk_in_circle_60fps", 3.3, 75), ("xia_angry_13_000_run", 2.0, 113),
         ("xia_angry_13_000_run", 3.3, 113), ("xia_old_13_000_run", 2.0, 120),
         ("xia_old_13_000_run", 3.3, 120))
READINGS = ("yardstick", "root net", "hips net", "per stride", "path")


def readings(motion: Motion, data: np.ndarray, stride: int) -> dict[str, float]:
    """Each of READINGS of ``data`` (the motion's channels), deg/s."""
    clip = pose_clip(motion, data)
    fps = motion.fps
    hips = np.degrees(heading(clip.kin))
    left, right = hip_joints(clip.kin)
    pelvis = 0.5 * (clip.kin.positions[:, left] + clip.kin.positions[:, right])
    x, pose = to_pose_signals(data, motion.channels, fps=fps)
    root = pose.root
    yaw = np.degrees(_heading(quat_from_euler(root.rot.order, data[list(root.rot.rows)])))
    chord = pelvis[stride:] - pelvis[:-stride]
    direction = np.degrees(np.unwrap(np.arctan2(chord[:, 0], chord[:, 2])))
    turning = x[root.rot_row("Y")]
    seconds = (hips.size - 1) / fps
    return {"yardstick": turn_rate(clip), "root net": (yaw[-1] - yaw[0]) / seconds,
            "hips net": (hips[-1] - hips[0]) / seconds,
            "per stride": float(np.convolve(turning, np.ones(stride) / stride, "valid").mean()),
            "path": float(np.polyfit(np.arange(direction.size) / fps, direction, 1)[0])}


def line(label: str, got: dict[str, float], clip: dict[str, float] | None = None) -> str:
    cells = []
    for key in READINGS:
        ratio = f" ({got[key] / clip[key]:6.3f})" if clip is not None and abs(clip[key]) > 1e-9 else ""
        cells.append(f"{key} {got[key]:7.2f}{ratio}")
    return f"    {label:10s} " + "  ".join(cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", type=Path, default=CORPUS)
    parser.add_argument("--code", type=Path, help="also retime with this checkout's motioncore (the baseline)")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    import motioncore

    packages = {"ours": motioncore}
    if args.code:
        from retime_speed import load_checkout

        packages["baseline"] = load_checkout(args.code.resolve())
    print("turn readings, deg/s (output over input in brackets); open retimes, method auto")
    for name, factor, stride in CELLS:
        motion = read_bvh(args.corpus / f"{name}.bvh")
        path = args.corpus / f"{name}.bvh"  # each package reads its own Motion
        outputs = {label: package.retime(package.read_bvh(path), factor=factor)
                   for label, package in packages.items()}
        clip = readings(motion, np.asarray(motion.data, dtype=np.float64), stride)
        print(f"  {name} x{factor} (stride window {stride} frames)")
        print(line("input", clip))
        for label, result in outputs.items():
            print(line(label, readings(motion, np.asarray(result.data, dtype=np.float64), stride), clip)
                  + f"   [{result.report.path}]")


if __name__ == "__main__":
    main()
