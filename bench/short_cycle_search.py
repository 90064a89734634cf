"""The short-clip cycle search (retime._short_cycle) against the per-window
scan it replaced (one pace.seam_cost call per (start, length)), on every
corpus clip whose detected period leaves room for it: the same (start,
length), and both timed in the same run.

    .venv/bin/python bench/short_cycle_search.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import importlib
import math
import time
import warnings
from pathlib import Path

import numpy as np

from motioncore import read_bvh
from motioncore.pace import seam_cost

rt = importlib.import_module("motioncore.retime")
CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus"


def scan(an, period: float) -> tuple[int, int]:
    """The former search: one seam test per (length, start), the first best kept."""
    x, n = an.sig.x, an.sig.x.shape[1]
    rows = rt._rotation_rows(an.sig)
    best = (math.inf, 0, int(round(period)))
    lo = max(2, int(math.ceil((1.0 - rt._SHORT_CYCLE_SLACK) * period)))
    hi = min(n - 2, int(math.floor((1.0 + rt._SHORT_CYCLE_SLACK) * period)))
    for p in range(lo, hi + 1):
        for a in range(rt._short_fade(p, n), n - p):
            cost = seam_cost(x, a, a + p, an.fps, rows=rows)
            if cost is not None and cost < best[0]:
                best = (cost, a, p)
    return best[1], best[2]


def best_of(f, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def searched(m) -> list[tuple[object, float]]:
    """The (analysis, period) pairs retime's short-clip search is asked for
    when this clip is retimed ×0.5, ×2 and ×3.3, open and loop."""
    calls: list[tuple[object, float]] = []
    search = rt._short_cycle

    def record(an, period):
        if all(an is not a or period != p for a, p in calls):
            calls.append((an, period))
        return search(an, period)

    rt._short_cycle = record
    try:
        plan = rt.prepare_retime(m)
        for factor in (0.5, 2.0, 3.3):
            for loop in (False, True):
                try:
                    rt.retime(m, factor=factor, loop=loop, plan=plan)
                except Exception:  # a clip the retime refuses (a 1-frame rest pose)
                    pass
    finally:
        rt._short_cycle = search
    return calls


def cold_retime(repeat: int) -> None:
    """A cold retime (no plan) of the Xia old run ×2, with either search."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = read_bvh(CORPUS / "xia_old_13_000_run.bvh")
    search = rt._short_cycle
    try:
        rt._short_cycle = scan
        t_old, a = best_of(lambda: rt.retime(m, factor=2.0), repeat)
    finally:
        rt._short_cycle = search
    t_new, b = best_of(lambda: rt.retime(m, factor=2.0), repeat)
    same = np.array_equal(a.data, b.data)
    print(f"cold retime xia_old_13_000_run x2 (no plan), best of {repeat}: scan {1e3 * t_old:.1f} ms, "
          f"vectorised {1e3 * t_new:.1f} ms; outputs {'identical' if same else 'DIFFER'}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    clips = sorted(CORPUS.glob("*.bvh"))
    same = checked = 0
    total_old = total_new = 0.0
    print(f"{'clip':42s} {'n':>5s} {'period':>7s} {'scan (start,len)':>17s} {'new':>11s} "
          f"{'scan ms':>8s} {'new ms':>7s}")
    for path in clips:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                calls = searched(read_bvh(path))
            except Exception as exc:  # an odd file the reader refuses
                print(f"{path.stem:42s} not read: {type(exc).__name__}")
                continue
        if not calls:
            print(f"{path.stem:42s} does not take the short-clip path")
        for an, period in calls:
            n = an.sig.x.shape[1]
            t_old, old = best_of(lambda: scan(an, period), args.repeat)
            t_new, new = best_of(lambda: rt._short_cycle(an, period), args.repeat)
            checked += 1
            same += old == new
            total_old += t_old
            total_new += t_new
            print(f"{path.stem:42s} {n:5d} {period:7.2f} {str(old):>17s} {str(new):>11s} "
                  f"{1e3 * t_old:8.1f} {1e3 * t_new:7.1f}{'' if old == new else '  DIFFERENT'}")
    cold_retime(args.repeat)
    print(f"same (start, length) on {same} of {checked} searches ({len(clips)} clips); "
          f"search time, best of {args.repeat}, summed: scan {1e3 * total_old:.1f} ms, "
          f"vectorised {1e3 * total_new:.1f} ms")


if __name__ == "__main__":
    main()
