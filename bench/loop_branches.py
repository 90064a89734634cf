"""PFNN loops' Euler seams: each joint's last frame on its first frame's branch, beside the undo alone.

    .venv/bin/python bench/loop_branches.py            # 10 durations x 3 rates x 2 clips (needs ../shared/corpus)

A game server's day of loops (``POST /v1/retime`` by ``duration_s``, with
``loop``, at the input rate and at fps 30 and 60, through
``Operation.execute``): for each loop, the largest difference between the first
and the last frame of any non-root rotation channel (a tool that loops the
curves by their values, such as Blender's Cycles modifier, spins the joint by
that much at every seam), with ``motioncore.pose_signals.loop_on_first_branch``
(ours) and with it switched off (the undo's frame-to-frame branch alone, as
before), in the same run; and, for ours, how far the branch changes it made
turn the joint where a tool interpolates the channels (the report's notes).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motioncore import read_bvh  # noqa: E402
from motioncore.pose_signals import root_motion_joint  # noqa: E402
from motioncore.rotations import rotation_rows  # noqa: E402
from service.operations import OPERATIONS  # noqa: E402

CORPUS = ROOT.parent / "shared" / "corpus"
CLIPS = ("pfnn_NewCaptures10_000_walk", "pfnn_LocomotionFlat04_000_jog")
RETIME = sys.modules["motioncore.retime"]  # (motioncore.retime the attribute is the function)


def seams(motion, durations, *, closing: bool) -> tuple[list[float], list[float]]:
    """The largest non-root channel seam of each loop, and the branch changes' turns."""
    root = root_motion_joint(motion.data, motion.channels)
    rows = [i for i in rotation_rows(motion.channels) if not motion.channels[i].startswith(f"{root}.")]
    kept = RETIME.loop_on_first_branch
    if not closing:
        RETIME.loop_on_first_branch = lambda data, channels, skip=(): (data, ())
    try:
        out_seams, turns = [], []
        for duration in durations:
            for fps in (None, 30.0, 60.0):
                params = {"duration_s": float(duration), "loop": True, **({"fps": fps} if fps else {})}
                out = OPERATIONS["retime"].execute(params, store=None, progress=lambda p: None, motion=motion)
                out_seams.append(float(np.abs(out.motion.data[rows, -1] - out.motion.data[rows, 0]).max()))
                turns += [float(n.split("at most ")[1].split("°")[0])
                          for n in out.fields["report"]["notes"] if "change branch" in n]
        return out_seams, turns
    finally:
        RETIME.loop_on_first_branch = kept


def main() -> None:
    if not CORPUS.is_dir():
        print(f"skipped: no corpus at {CORPUS}")
        return
    durations = np.round(np.random.default_rng(10).uniform(2.5, 12.0, 10), 2)
    print(f"{'clip':30} {'way':6} {'loops':>5} {'seam>30°':>8} {'seam>300°':>9} {'max seam°':>9} "
          f"{'changes':>7} {'turn° max':>9}")
    for name in CLIPS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(CORPUS / f"{name}.bvh")
        for way, closing in (("ours", True), ("before", False)):
            s, turns = seams(motion, durations, closing=closing)
            s = np.array(s)
            print(f"{name:30} {way:6} {s.size:5d} {int((s > 30).sum()):8d} {int((s > 300).sum()):9d} "
                  f"{s.max():9.1f} {len(turns):7d} {max(turns, default=0.0):9.2f}")


if __name__ == "__main__":
    main()
