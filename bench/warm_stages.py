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

- ``--detail``: the feet stage and the report's output side split further
  (the functions they call, wrapped the same way: :data:`DETAIL`).
- ``--cold``: each request as the service's cold one runs it (a new motion:
  ``prepare_retime``, then the retime with that plan), with
  ``prepare_retime``'s line and the stages of the cycle decision it leaves to
  the first retime (:data:`COLD`).
- ``--code DIR``: the same requests by another checkout's ``motioncore``
  (``DIR/motioncore``, as ``bench/retime_speed.py --code`` loads it), request
  by request in turn with ours (ours, theirs, ours, …: the machine's drift
  reaches both alike), its stage table beside ours and the two whole-retime
  medians with their ratio, e.g. ``git archive main | tar -x -C /tmp/base``
  then ``--code /tmp/base``. Both trees' answers are compared (bit-identical,
  or the request whose channels differ is named).

Run:  .venv/bin/python bench/warm_stages.py [--requests 60] [--clip cmu_12_01_walk] [--detail] [--cold] [--code DIR]
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import scipy.fft

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT))

import motioncore as mc  # noqa: E402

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
# --detail: (module, name, what) inside the feet stage and the report's output side
# (each also inside its stage's line above; a function called by two stages counts in both).
DETAIL = [
    ("kinematics", "chain_pose", "feet: FK of the root, foot points and leg chains"),
    ("foot_contact", "_root_correction", "feet: the root path's correction (stance weights, bound)"),
    ("foot_contact", "_planted_share", "feet: the output's planted share (IK or not)"),
    ("foot_contact", "stance_weights", "feet: contact weights (root's and IK's)"),
    ("foot_contact", "_pin_legs", "feet: the leg IK, all of it"),
    ("foot_contact", "_foot_shift", "  IK: each foot's shift onto its anchors"),
    ("foot_contact", "_bend_legs", "  IK: two-bone rotations, back to Euler"),
    ("retime", "_output_figures", "report: steps, range, Welch of the output"),
    ("retime", "_period_change", "report: YIN of the output"),
]
# --cold: the analysis (module, name, what), each also inside a line above or prepare_retime's.
COLD = [
    ("retime", "prepare_retime", "cold: the whole length-independent analysis"),
    ("retime", "_continuous_signals", "  prepare: rotations on the rotation group, the root's signals"),
    ("retime", "_detect", "  prepare: the cycle (windowed autocorrelation)"),
    ("retime", "_measure_input", "  prepare: the report's input side"),
    ("retime", "analyse_feet", "  prepare: the feet stage's input side"),
    ("retime", "_blocks_closure", "2b: does the pose come back after the cycle (first retime)"),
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


def _timers(core: ModuleType, detail: bool, cold: bool = False) -> list[Timed]:
    """The wrappers of ``core``'s stages (and, with ``detail``, of :data:`DETAIL`;
    with ``cold``, of :data:`COLD`), installed: each is the module attribute
    its callers look up."""
    rt = sys.modules[core.__name__ + ".retime"]
    timers = [Timed(rt, name) for name, _ in STAGES]
    if cold:
        timers += [Timed(rt, name) for _, name, _ in COLD]
    if detail:
        for module, name, _ in DETAIL:
            timers.append(Timed(importlib.import_module(f"{core.__name__}.{module}"), name))
            if module == "kinematics":  # the feet stage imported it by name
                timers.append(Timed(sys.modules[core.__name__ + ".foot_contact"], name))
    for t in timers:
        if t.module is rt and t.name == "_run_overlap_add":  # called through retime's table
            rt._RUNNERS["overlap-add"] = t
        else:
            setattr(t.module, t.name, t)
    return timers


def _remove(core: ModuleType, timers: list[Timed]) -> None:
    rt = sys.modules[core.__name__ + ".retime"]
    for t in timers:
        if t.module is rt and t.name == "_run_overlap_add":
            rt._RUNNERS["overlap-add"] = t.inner
        else:
            setattr(t.module, t.name, t.inner)


class Tree:
    """One checkout's core with its motion, plan and figures."""

    def __init__(self, label: str, core: ModuleType, path: Path, detail: bool, cold: bool) -> None:
        self.label, self.core = label, core
        self.motion = core.read_bvh(path)
        self.plan = core.prepare_retime(self.motion)
        self.detail, self.cold = detail, cold
        self.rt = sys.modules[core.__name__ + ".retime"]
        self.whole: list[float] = []
        self.bare: list[float] = []
        self.plain: list[float] = []
        self.stages: dict[str, list[float]] = {}
        self.paths: set[str] = set()
        self.answers: list[np.ndarray] = []

    def warm_up(self, lengths: list[int]) -> None:
        for n_out in lengths:  # (first-use caches, allocator)
            self.request(n_out)

    def request(self, n_out: int, measure: bool = True):
        """One request: warm, with the kept plan; cold, with a plan made now
        (the service's cold request: prepare_retime, then the retime with it)."""
        plan = self.rt.prepare_retime(self.motion) if self.cold else self.plan
        return self.core.retime(self.motion, frames=n_out, plan=plan, measure=measure)

    def timed(self, n_out: int, timers: list[Timed]) -> None:
        for t in timers:
            t.total = 0.0
        t0 = clock()
        result = self.request(n_out)
        self.whole.append(clock() - t0)
        self.paths.add(result.report.path)
        self.answers.append(np.asarray(result.data))
        for t in timers:
            key = f"{t.module.__name__.rsplit('.', 1)[-1]}.{t.name}"
            self.stages.setdefault(key, []).append(t.total)

    def untimed(self, n_out: int) -> None:  # (without the wrappers)
        t0 = clock()
        self.request(n_out, measure=False)
        self.bare.append(clock() - t0)
        t0 = clock()
        self.request(n_out)
        self.plain.append(clock() - t0)

    def stage(self, module: str, name: str) -> float:
        # a kinematics function is timed where the feet stage calls it
        key = f"{'foot_contact' if module == 'kinematics' else module}.{name}"
        return med(self.stages.get(key, [0.0]))


def med(v: list[float]) -> float:
    return statistics.median(v) * 1e3


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--requests", type=int, default=60)
    parser.add_argument("--clip", default="cmu_12_01_walk")
    parser.add_argument("--detail", action="store_true", help="split the feet stage and the report further")
    parser.add_argument("--cold", action="store_true", help="a new motion each request (its analysis too)")
    parser.add_argument("--code", type=Path, default=None,
                        help="another checkout, run request by request in turn with this one")
    args = parser.parse_args(argv)
    path = CORPUS / f"{args.clip}.bvh"
    if not path.is_file():
        print(f"skipped: {path} is absent")
        return 0
    trees = [Tree("ours", mc, path, args.detail, args.cold)]
    if args.code is not None:
        sys.path.insert(0, str(ROOT / "bench"))
        from retime_speed import describe, load_checkout
        trees.append(Tree(f"--code {describe(args.code)}", load_checkout(args.code), path, args.detail,
                          args.cold))
    lengths = [560 + (7 * i) % 90 for i in range(args.requests)]
    for tree in trees:
        tree.warm_up(lengths[:5])
    for n_out in lengths:  # in turn: one request of each tree, then the next length
        for tree in trees:
            timers = _timers(tree.core, args.detail, args.cold)
            try:
                tree.timed(n_out, timers)
            finally:
                _remove(tree.core, timers)
    for n_out in lengths:
        for tree in trees:
            tree.untimed(n_out)

    x = np.random.default_rng(0).normal(size=(trees[0].motion.data.shape[0], 600))
    dct = []
    for _ in range(args.requests):
        t0 = clock()
        scipy.fft.idct(scipy.fft.dct(x, type=4, axis=1, norm="ortho"), type=4, axis=1, norm="ortho")
        dct.append(clock() - t0)
    for tree in trees:
        _print_tree(tree, args, med(dct))
    if len(trees) == 2:
        ours, theirs = trees
        differ = [n for n, a, b in zip(lengths, ours.answers, theirs.answers)
                  if a.shape != b.shape or not np.array_equal(a, b)]
        print(f"whole retime (without the wrappers), in turn: ours {med(ours.plain):.2f} ms, "
              f"--code {med(theirs.plain):.2f} ms: ours/theirs {med(ours.plain) / med(theirs.plain):.3f}; "
              f"with the wrappers {med(ours.whole) / med(theirs.whole):.3f}")
        print("answers: " + ("bit-identical on every request" if not differ else
                             f"DIFFER on {len(differ)} of {len(lengths)} requests (frames {differ[:5]} …)"))
    return 0


def _print_tree(tree: Tree, args: argparse.Namespace, dct_ms: float) -> None:
    motion = tree.motion
    total = med(tree.whole)
    print(f"[{tree.label}] {args.clip} {motion.data.shape}, {args.requests} {'cold' if tree.cold else 'warm'} "
          "requests of 560-649 frames "
          f"(path: {', '.join(sorted(tree.paths))}); median ms per request")
    accounted = 0.0
    for name, what in STAGES:
        v = tree.stage("retime", name)
        accounted += v
        print(f"  {name:18s} {v:7.2f}  {v / total:5.0%}  {what}")
    print(f"  {'rest':18s} {total - accounted:7.2f}  {(total - accounted) / total:5.0%}  "
          "plan check, end segments, rate scaling, copies")
    for module, name, what in COLD if tree.cold else ():
        v = tree.stage(module, name)
        print(f"    {name:16s} {v:7.2f}  {v / total:5.0%}  {what}")
    if args.detail:
        for module, name, what in DETAIL:
            v = tree.stage(module, name)
            print(f"    {name:16s} {v:7.2f}  {v / total:5.0%}  {what}")
    print(f"  {'whole retime':18s} {total:7.2f}  ({med(tree.plain):.2f} without the timing wrappers)")
    print(f"  {'measure=False':18s} {med(tree.bare):7.2f}  (the retime without the output side of the "
          "report; interleaved with the line above)")
    floor = total - sum(tree.stage("retime", name) for name in ("plant_feet", "_measure", "_report", "_root_report")) \
        - tree.stage("retime", "prepare_retime")
    print(f"  {'floor':18s} {floor:7.2f}  (without the feet stage and the report"
          f"{', nor prepare_retime' if tree.cold else ''})")
    print(f"  DCT-IV round trip of ({motion.data.shape[0]}, 600): {dct_ms:.3f} ms; the whole retime is "
          f"{total / dct_ms:.0f}x it, the floor {floor / dct_ms:.0f}x")


if __name__ == "__main__":
    raise SystemExit(main())
