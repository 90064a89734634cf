"""The root's path of a retimed walk on a closed path: does it walk the input's path again?

    .venv/bin/python bench/root_path.py                  # the circle walk (needs ../shared)
    .venv/bin/python bench/root_path.py --clips NAME...  # other corpus clips

No pose-space figure sees the path's shape: mean speed and mean turning rate
can match while the walker bends tighter and drifts off the input's circle
(issue 12: the Mixamo circle walk x2, each stride's arc repeated in place,
A A B B ...). For a clip whose path closes (it ends within a stride of where it
started), a retime that keeps the gait walks that same path again: every
output pelvis position lies on the input's path. Printed per method and factor:

- off path: the distance of each output pelvis position (the hips' midpoint,
  as the yardstick reads it) to the nearest input pelvis position, in units of
  the input's median pelvis step per frame, median / max;
- end gap: how far from its start the output ends, same units (a whole number
  of laps ends at the start);
- turn: the output's total heading change over the input's (x2: 2).

Beside ``auto``: ``harmonic`` (another method of ours) and ``resample`` (the
baseline that keeps the path and changes the cadence: the same path, slower).
Open retimes only; a loop is scored by the pose bench.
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

from motioncore import read_bvh, retime  # noqa: E402
from motioncore.kinematics import forward_kinematics, heading, hip_joints  # noqa: E402

FACTORS = (0.5, 2.0, 3.3)
METHODS = ("auto", "harmonic", "resample")


def pelvis_path(motion, data=None) -> tuple[np.ndarray, np.ndarray]:
    """(pelvis X/Z per frame [shape=(n_frames, 2)], unwrapped heading per frame, radians)."""
    kin = forward_kinematics(motion, data)
    left, right = hip_joints(kin)
    return 0.5 * (kin.positions[:, left] + kin.positions[:, right])[:, [0, 2]], heading(kin)


def path_figures(path_in: np.ndarray, yaw_in: np.ndarray, path_out: np.ndarray,
                 yaw_out: np.ndarray) -> tuple[float, float, float, float]:
    step = float(np.median(np.hypot(*np.diff(path_in, axis=0).T)))
    off = np.empty(len(path_out))
    for a in range(0, len(path_out), 512):
        d = path_out[a : a + 512, None, :] - path_in[None, :, :]
        off[a : a + 512] = np.sqrt((d * d).sum(-1)).min(axis=1)
    gap = float(np.hypot(*(path_out[-1] - path_out[0])))
    turn = (yaw_out[-1] - yaw_out[0]) / (yaw_in[-1] - yaw_in[0])
    return float(np.median(off)) / step, float(off.max()) / step, gap / step, float(turn)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=["mixamo_walk_in_circle_60fps"])
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"no corpus at {CORPUS}: nothing to measure")
        return 0
    for name in args.clips:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(CORPUS / f"{name}.bvh")
        path_in, yaw_in = pelvis_path(motion)
        step = float(np.median(np.hypot(*np.diff(path_in, axis=0).T)))
        closes = np.hypot(*(path_in[-1] - path_in[0])) / step
        print(f"\n{name}: {motion.n_frames} frames, the path ends {closes:.1f} steps from "
              f"its start, turning {np.degrees(yaw_in[-1] - yaw_in[0]):.0f} deg")
        print(f"  {'method':9s} {'x':>4s}  {'off path med':>12s} {'max':>8s} {'end gap':>8s} "
              f"{'turn':>6s}  path")
        for method in METHODS:
            for factor in FACTORS:
                result = retime(motion, factor=factor, method=method)
                path_out, yaw_out = pelvis_path(motion, result.data)
                med, top, gap, turn = path_figures(path_in, yaw_in, path_out, yaw_out)
                print(f"  {method:9s} {factor:4.1f}  {med:12.2f} {top:8.2f} {gap:8.1f} "
                      f"{turn:6.2f}  {result.report.path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
