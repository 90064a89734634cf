"""``retime(method="harmonic", plan=plan)`` warm against cold (issue 14): the
harmonic analysis (``harmonics.harmonic_clock``: the decomposition's phase,
a steady drift, a repeated phrase) is kept on the plan on first use, so a
second request for another length only synthesises and measures.

One process, per clip: the plan is made (``prepare_retime``), then requests of
a new length each (open and loop) are timed, thread CPU per call, each with
the plan and again without one, and printed: the first request with the plan
(it makes the analysis), the median of the later ones (warm), the median
without a plan (cold, what every request paid before), and whether every
answer with the plan is bit for bit the one without. With ``--code DIR`` the same requests run after ours, clip by clip, through
another checkout's ``motioncore`` (the baseline, e.g. the tree before this
change: ``mkdir /tmp/before && git archive 2a9896e motioncore | tar -x -C
/tmp/before``), and its answers are compared with ours, bit for bit.

    .venv/bin/python bench/harmonic_warm.py [--code DIR] [--calls 6] [--clips NAME ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retime_speed import describe, load_checkout  # noqa: E402

import motioncore  # noqa: E402

CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus"
CLIPS = ("mixamo_walk_in_circle_60fps", "cmu_12_01_walk", "pfnn_LocomotionFlat04_000_jog")


def cpu_ms(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.thread_time()
    out = fn()
    return 1e3 * (time.thread_time() - t0), out


def requests(calls: int) -> list[tuple[float, bool]]:
    """(factor, loop) of each timed request: a new length every time."""
    factors = np.linspace(1.3, 3.1, calls)
    return [(round(float(f), 3), i % 2 == 1) for i, f in enumerate(factors)]


def run_clip(core: ModuleType, path: Path, calls: int) -> tuple[dict[str, float], list[np.ndarray], bool]:
    """Times of one tree on one clip, its answers with the plan, and whether
    each is bit for bit the answer without one."""
    motion = core.read_bvh(path)
    plan = core.prepare_retime(motion, method="harmonic")
    outs, warm, cold, same = [], [], [], True
    for factor, loop in requests(calls):
        ms, r = cpu_ms(lambda: core.retime(motion, factor=factor, loop=loop, method="harmonic", plan=plan))
        warm.append(ms)
        outs.append(r.data)
        ms, r0 = cpu_ms(lambda: core.retime(motion, factor=factor, loop=loop, method="harmonic"))
        cold.append(ms)
        same = same and np.array_equal(r.data, r0.data)
    return {"first": warm[0], "warm": statistics.median(warm[1:]), "cold": statistics.median(cold)}, outs, same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--code", type=Path, help="another checkout's motioncore (the baseline)")
    parser.add_argument("--calls", type=int, default=6, help="requests per clip (≥ 2)")
    parser.add_argument("--clips", nargs="+", default=list(CLIPS))
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"corpus not found at {CORPUS}; nothing to time")
        return
    warnings.simplefilter("ignore")
    baseline = load_checkout(args.code.resolve()) if args.code else None
    calls = max(2, args.calls)
    print(f"method=harmonic, {calls} requests per clip (factors 1.3…3.1, open and loop alternating), "
          "thread CPU ms per request")
    if baseline is not None:
        print(f"  baseline: {describe(args.code)}")
    print(f"  {'clip':34s} {'tree':8s} {'1st (plan)':>10s} {'warm med':>9s} {'cold med':>9s} "
          f"{'warm/cold':>9s}  with plan = without")
    for name in args.clips:
        path = CORPUS / f"{name}.bvh"
        trees = [("ours", motioncore)] + ([("baseline", baseline)] if baseline is not None else [])
        answers = {}
        for label, core in trees:
            t, answers[label], same = run_clip(core, path, calls)
            print(f"  {name[:34]:34s} {label:8s} {t['first']:10.1f} {t['warm']:9.1f} {t['cold']:9.1f} "
                  f"{t['warm'] / t['cold']:9.2f}  {same}")
        if baseline is not None:
            same = all(np.array_equal(a, b) for a, b in zip(answers["ours"], answers["baseline"]))
            print(f"  {'':34s} answers bit-identical to the baseline's: {same}")


if __name__ == "__main__":
    main()
