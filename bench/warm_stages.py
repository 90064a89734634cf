"""Where a warm retime's core time goes, stage by stage, and what is left
without the stages a game server might argue about (the feet, the report).

The service bench's warm request (``bench/service.py --only walk``: the CMU
walk, 524 frames × 96 channels, a stored motion with its plan, a new length
each request, about 600 frames) is run in process: ``retime(plan=)``, then
``retime(plan=, measure=False)`` (no output side of the quality report), and
the stages of the first are timed by wrapping the functions ``retime`` calls
(the wrappers' own cost, about 1 µs a call, is in the "rest" line), all in
this thread's CPU time (``time.thread_time``). Printed:
median ms per request of each stage and of the whole, and the core's floor
without the feet stage and the report, beside one DCT-IV round trip of the
same (96, 600) array (the speed bar's unit: ``bench/retime_speed.py``).

Run:  .venv/bin/python bench/warm_stages.py [--requests 60] [--clip cmu_12_01_walk]
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.fft

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT))

import motioncore as mc  # noqa: E402

rt = importlib.import_module("motioncore.retime")

# The CPU time of this thread: other processes' time slices on a shared machine are not counted.
clock = time.thread_time

# The stages: the names retime's module calls them by, and what they are.
STAGES = [
    ("_decide", "2b: the path (blocks, loop layout)"),
    ("_run_overlap_add", "3: synthesis (LCT blocks overlap-added)"),
    ("_measure", "report: output side of the quality figures"),
    ("_root_report", "report: root velocity"),
    ("_restore_posed", "4: undo (rotations back to Euler, root path)"),
    ("plant_feet", "4b: feet stage (FK, contacts, IK)"),
    ("_report", "5: report object"),
]


class Timed:
    """``module.name`` wrapped: each call's seconds added to ``self.total``."""

    def __init__(self, module, name: str) -> None:
        self.module, self.name, self.inner, self.total = module, name, getattr(module, name), 0.0

    def __call__(self, *args, **kwargs):
        t0 = clock()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.total += clock() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--requests", type=int, default=60)
    parser.add_argument("--clip", default="cmu_12_01_walk")
    args = parser.parse_args(argv)
    path = CORPUS / f"{args.clip}.bvh"
    if not path.is_file():
        print(f"skipped: {path} is absent")
        return 0
    motion = mc.read_bvh(path)
    plan = mc.prepare_retime(motion)
    lengths = [560 + (7 * i) % 90 for i in range(args.requests)]
    for n_out in lengths[:5]:  # warm up (first-use caches, allocator)
        mc.retime(motion, frames=n_out, plan=plan)

    # retime calls the synthesis through its table of runners, the rest by name.
    timers = [Timed(rt, name) for name, _ in STAGES]
    runner = rt._RUNNERS["overlap-add"]
    per_stage: dict[str, list[float]] = {name: [] for name, _ in STAGES}
    whole, bare, plain, paths = [], [], [], set()
    for t in timers:
        if t.name == "_run_overlap_add":
            rt._RUNNERS["overlap-add"] = t
        else:
            setattr(rt, t.name, t)
    try:
        for n_out in lengths:
            for t in timers:
                t.total = 0.0
            t0 = clock()
            result = mc.retime(motion, frames=n_out, plan=plan)
            whole.append(clock() - t0)
            paths.add(result.report.path)
            for t in timers:
                per_stage[t.name].append(t.total)
    finally:
        for t in timers:
            setattr(rt, t.name, t.inner)
        rt._RUNNERS["overlap-add"] = runner
    for n_out in lengths:  # (without the wrappers)
        t0 = clock()
        mc.retime(motion, frames=n_out, plan=plan, measure=False)
        bare.append(clock() - t0)
        t0 = clock()
        mc.retime(motion, frames=n_out, plan=plan)
        plain.append(clock() - t0)

    x = np.random.default_rng(0).normal(size=(motion.data.shape[0], 600))
    dct = []
    for _ in range(args.requests):
        t0 = clock()
        scipy.fft.idct(scipy.fft.dct(x, type=4, axis=1, norm="ortho"), type=4, axis=1, norm="ortho")
        dct.append(clock() - t0)

    med = lambda v: statistics.median(v) * 1e3  # noqa: E731
    total = med(whole)
    print(f"{args.clip} {motion.data.shape}, {args.requests} warm requests of 560-649 frames "
          f"(path: {', '.join(sorted(paths))}); median ms per request")
    accounted = 0.0
    for name, what in STAGES:
        v = med(per_stage[name])
        accounted += v
        print(f"  {name:18s} {v:7.2f}  {v / total:5.0%}  {what}")
    print(f"  {'rest':18s} {total - accounted:7.2f}  {(total - accounted) / total:5.0%}  "
          "plan check, end segments, rate scaling, copies")
    print(f"  {'whole retime':18s} {total:7.2f}  ({med(plain):.2f} without the timing wrappers)")
    print(f"  {'measure=False':18s} {med(bare):7.2f}  (the retime without the output side of the "
          "report; interleaved with the line above)")
    floor = total - med(per_stage["plant_feet"]) - med(per_stage["_measure"]) - med(per_stage["_report"]) \
        - med(per_stage["_root_report"])
    print(f"  {'floor':18s} {floor:7.2f}  (without the feet stage and the report)")
    print(f"  DCT-IV round trip of ({motion.data.shape[0]}, 600): {med(dct):.3f} ms; the whole retime is "
          f"{total / med(dct):.0f}x it, the floor {floor / med(dct):.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
