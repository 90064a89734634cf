"""The first loop request after ``prepare_retime`` (``POST /v1/motions?analyse=true``):
what it still has to build, timed beside another tree's in the same run, and
whether the answers are the same.

For each clip: ``prepare_retime``, then loops of several lengths (a short
loop of about one stride first: the short-clip cycle search and the cycle
closure search; then 3.7 s: the stride marks), each with the plan, each timed;
then the same with ``--code DIR``'s ``motioncore`` (e.g. ``git archive main
motioncore | tar -x -C /tmp/base``). Printed per request: ours and theirs in
ms of this thread's CPU time, and ``same`` when the output channels and the report are bit-identical
(else the largest change over a channel's range). One clip is also brought to
960 fps (``motioncore.frame_rate``), and two excerpts of 1.2-1.3 strides whose
detected period is a part of one: the closure search for the stride then
tries some 1300 lengths.

Skips (exit 0, says so) when ``../shared/corpus`` is absent.

Run:  .venv/bin/python bench/loop_prepare.py [--code DIR] [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT / "bench"))
from retime_digest import load_core, relative_change  # noqa: E402

# This thread's CPU time: other processes' time slices on a shared machine are not counted.
clock = time.thread_time

# (clip, frames kept or None for all, output fps to bring it to first or None,
# loop durations in seconds)
CASES = [
    ("pfnn_NewCaptures10_000_walk.bvh", None, None, (1.0, 1.1, 3.7)),
    ("pfnn_LocomotionFlat04_000_jog.bvh", None, None, (1.0, 3.7)),
    ("pfnn_LocomotionFlat09_000_jog_run_walk.bvh", None, None, (1.0, 3.7)),
    ("cmu_12_01_walk.bvh", None, None, (1.0, 3.7)),
    ("xia_angry_13_000_run.bvh", None, 960.0, (1.0, 3.7)),
    # 1.2 and 1.3 strides whose detected period is a part of one: the closure
    # search for the stride (test_fragment_cycles), at 960 fps some 1300 lengths.
    ("mixamo_walk_in_circle_60fps.bvh", (400, 491), 960.0, (1.0, 3.7)),
    ("pfnn_NewCaptures10_000_walk.bvh", (1000, 1168), 960.0, (1.0, 3.7)),
]


def _motion(core: ModuleType, name: str, frames: tuple[int, int] | None, fps: float | None):
    motion = core.parse_bvh((CORPUS / name).read_text())
    if frames is not None:
        motion = motion.with_data(motion.data[:, frames[0] : frames[1]])
    if fps is None:
        return motion
    frame_rate = __import__(core.__name__ + ".frame_rate", fromlist=["x"])
    return frame_rate.apply_frame_rate(motion, frame_rate.plan_frame_rate(motion, fps=fps))


def run(core: ModuleType) -> dict[str, tuple[float, object]]:
    """{request: (seconds, answer)}; the answer is (data, report JSON) or the error's name."""
    retime_mod = sys.modules[core.__name__ + ".retime"]
    out: dict[str, tuple[float, object]] = {}
    for name, frames, fps, durations in CASES:
        motion = _motion(core, name, frames, fps)
        label = name.removesuffix(".bvh") + (f"[{frames[0]}:{frames[1]}]" if frames else "") + (
            f" at {fps:g} fps" if fps else "")
        t0 = clock()
        plan = retime_mod.prepare_retime(motion)
        out[f"{label}: prepare_retime"] = (clock() - t0, None)
        for d in durations:
            t0 = clock()
            try:
                r = retime_mod.retime(motion, duration_s=d, loop=True, plan=plan)
                answer: object = (np.asarray(r.data), json.dumps(r.report.to_dict(), sort_keys=True,
                                                                 default=str))
            except ValueError as e:  # the core's errors (a short loop's 422)
                answer = type(e).__name__
            out[f"{label}: loop {d:g} s"] = (clock() - t0, answer)
    return out


def same(a: object, b: object) -> str:
    if a is None and b is None:
        return ""
    if isinstance(a, str) or isinstance(b, str):
        return "same" if a == b else f"differs: {a if isinstance(a, str) else 'answer'} vs " \
                                      f"{b if isinstance(b, str) else 'answer'}"
    (ya, ra), (yb, rb) = a, b
    if ya.shape == yb.shape and np.array_equal(ya, yb) and ra == rb:
        return "same"
    return f"differs: largest change {relative_change(ya, yb):.2g} of a range, report " \
           f"{'same' if ra == rb else 'differs'}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--code", help="another checkout whose motioncore to time beside ours")
    args = parser.parse_args(argv)
    if not CORPUS.is_dir():
        print(f"skipped: {CORPUS} is absent")
        return 0
    ours = run(load_core(None))
    theirs = run(load_core(args.code)) if args.code else None
    print(f"{'request':66s} {'ours ms':>9s}" + (f" {'theirs ms':>10s}  answer" if theirs else ""))
    for key, (t, answer) in ours.items():
        line = f"{key:66s} {t * 1e3:9.1f}"
        if theirs is not None:
            t_b, answer_b = theirs[key]
            line += f" {t_b * 1e3:10.1f}  {same(answer, answer_b)}"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
