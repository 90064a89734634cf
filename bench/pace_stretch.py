"""Stretching a pace-varying clip: warm retime time and the root's route, ours beside a baseline.

    .venv/bin/python bench/pace_stretch.py                      # ours only
    .venv/bin/python bench/pace_stretch.py --code /tmp/before   # beside another checkout's motioncore

(``mkdir /tmp/before && git archive 28d367c motioncore | tar -x -C /tmp/before``.)
Per whole-file PFNN clip and factor (open): the warm ``retime`` (its
``prepare_retime`` plan reused), CPU time, median of ``--repeat`` calls,
interleaved with the baseline's so both come from one run; and the route the
output's pelvis (the hips' midpoint) walks: how far it goes outside the box
the input's pelvis keeps to, farthest and mean, in file units (a stretch that
repeats each stride's turn in place wanders off: issue 12). Needs ../shared.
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
sys.path.insert(0, str(ROOT / "bench"))
CORPUS = ROOT.parent / "shared" / "corpus"

import motioncore  # noqa: E402
from motioncore.kinematics import forward_kinematics, hip_joints  # noqa: E402
from retime_speed import describe, load_checkout  # noqa: E402

CELLS = (("pfnn_LocomotionFlat09_000_jog_run_walk", 3.3), ("pfnn_LocomotionFlat09_000_jog_run_walk", 2.0),
         ("pfnn_LocomotionFlat04_000_jog", 2.0), ("pfnn_LocomotionFlat04_000_jog", 3.3),
         ("pfnn_NewCaptures10_000_walk", 2.0), ("pfnn_NewCaptures10_000_walk", 3.3))


def outside_box(motion, data) -> tuple[float, float]:
    """(farthest, mean) distance of the output pelvis outside the input pelvis's X/Z box."""
    def pelvis(d=None):
        kin = forward_kinematics(motion, d)
        left, right = hip_joints(kin)
        return 0.5 * (kin.positions[:, left] + kin.positions[:, right])[:, [0, 2]]

    p_in, p_out = pelvis(), pelvis(data)
    off = np.maximum(np.maximum(p_in.min(axis=0) - p_out, p_out - p_in.max(axis=0)), 0.0).max(axis=1)
    return float(off.max()), float(off.mean())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", type=Path, help="also run this checkout's motioncore (the baseline)")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"no corpus at {CORPUS}: nothing to measure")
        return 0
    warnings.simplefilter("ignore")
    runs = [("ours", motioncore)]
    if args.code:
        runs.append(("baseline", load_checkout(args.code.resolve())))
        print(f"  baseline: {describe(args.code)}")
    print(f"  {'clip':40s} {'x':>4s}  {'run':12s} {'warm ms':>8s} {'out of box max':>15s} {'mean':>6s}")
    for name, factor in CELLS:
        setups = []
        for label, mod in runs:
            motion = mod.read_bvh(CORPUS / f"{name}.bvh")
            plan = mod.prepare_retime(motion)
            out = mod.retime(motion, factor=factor, plan=plan)  # (the plan's lazily made parts)
            setups.append((label, mod, motion, plan, out, []))
        for _ in range(args.repeat):
            for _, mod, motion, plan, _, times in setups:
                t0 = time.process_time()
                mod.retime(motion, factor=factor, plan=plan)
                times.append(time.process_time() - t0)
        for label, _, motion, _, out, times in setups:
            far, mean = outside_box(motion, out.data)
            print(f"  {name:40s} {factor:4.1f}  {label:12s} {1e3 * np.median(times):8.1f} "
                  f"{far:15.0f} {mean:6.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
