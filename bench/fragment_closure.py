"""Is a cycle candidate a cycle? The closure figure behind ``auto``'s test, on
real cycles and on parts of a stride.

For every corpus clip ``auto`` gives a cycle, and for excerpts of walks, jogs
and runs (in strides, a stride as the clip's whole-clip period gives it), this
prints the path ``auto`` takes without the closure test (the baseline, same
run: ``motioncore.cycle_seam.CYCLE_CLOSURE`` set to infinity), the candidate
cycle that path is built on (its first frame and length), its closure
(:func:`motioncore.cycle_seam.cycle_closure` of the legs' rotations: the seam's
mean squared distance over twice their variance within the candidate; the LCT
blocks: the best of 64 starts) and the path taken with the test. Then the
largest closure of a real cycle and the smallest of a part of a stride, beside
the threshold.

    .venv/bin/python bench/fragment_closure.py [--corpus ../shared/corpus]
"""

from __future__ import annotations

import argparse
import importlib
import math
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import motioncore  # noqa: E402
from motioncore.cycle_seam import CYCLE_CLOSURE, cycle_closure  # noqa: E402

R = importlib.import_module("motioncore.retime")

# Whole-clip strides (frames): auto's period of each whole clip; the circle
# walk's stride from its MANIFEST line (its whole clip repeats as a 376-frame lap).
STRIDES = {"cmu_12_01_walk.bvh": 153, "mixamo_walk_in_circle_60fps.bvh": 76,
           "pfnn_NewCaptures10_000_walk.bvh": 129, "pfnn_LocomotionFlat04_000_jog.bvh": 87,
           "xia_neutral_01_000_walk.bvh": 156}
STARTS = {"cmu_12_01_walk.bvh": (1, 100, 250), "mixamo_walk_in_circle_60fps.bvh": (0, 150, 400),
          "pfnn_NewCaptures10_000_walk.bvh": (300, 1000, 1700),
          "pfnn_LocomotionFlat04_000_jog.bvh": (300, 900), "xia_neutral_01_000_walk.bvh": (0, 100)}
FRAGMENTS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
CYCLES = (1.05, 1.1, 1.2, 1.3, 1.5, 2.0, 2.5)


def _analysis(motion: motioncore.Motion):
    raw, fps, names, m = R._coerce(motion, None, None)
    plan = R._prepare(raw, fps, names, "auto", None, motion=m)
    return plan.inner.analysis if plan.inner is not None else plan.analysis


def _candidate(an, n_out: int) -> tuple[str, float | None, int | None, int | None]:
    """Without the closure test: (path, closure, start, length) of its candidate."""
    saved = R.CYCLE_CLOSURE
    R.CYCLE_CLOSURE = math.inf
    try:
        d = R._decide(an, method="auto", loop=False, n_out=n_out)
    finally:
        R.CYCLE_CLOSURE = saved
    f = an.closure_features
    if d.path == "tile":
        start = d.loop_start or 0
        return d.path, cycle_closure(f, start, d.seam_period), start, d.seam_period
    if d.path == "cycle-splice":
        start, length = an.short_cycle(an.period)
        w = max(2, int(round(R._CLOSURE_WINDOW_S * an.fps)))
        return d.path, cycle_closure(f, start, length, window=w), start, length
    if d.path in ("overlap-add", "lct-coefficients"):
        closure, start = an.best_closure(int(round(d.period)))
        return d.path, closure, start, int(round(d.period))
    return d.path, None, None, None


def _line(label: str, motion: motioncore.Motion, kind: str, table: dict[str, list[float]],
          stride: float | None = None) -> None:
    an = _analysis(motion)
    n = an.sig.x.shape[1]
    before, closure, start, length = _candidate(an, 2 * n)
    d = R._decide(an, method="auto", loop=False, n_out=2 * n)
    after = d.path if d.path == "reparam" else f"{d.path} on {d.period:.0f} f"
    if closure is None:
        print(f"  {label:44s} {n:5d}  {before:13s} {'—':>17s} {'—':>8s}  {after}")
        return
    strides = "" if stride is None else f" (candidate {length / stride:.2f} strides)"
    if kind == "cycle" and stride is not None and abs(length / stride - round(length / stride)) > 0.15:
        kind = "wrong length"  # an excerpt of whole strides whose candidate is not
    table[kind].append(closure)
    print(f"  {label:44s} {n:5d}  {before:13s} {start:6d} +{length:5d}f {closure:8.3f}  {after}"
          f"{strides}{'  [candidate of the wrong length]' if kind == 'wrong length' else ''}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(pathlib.Path(__file__).resolve().parents[2]
                                            / "shared" / "corpus"))
    args = ap.parse_args()
    corpus = pathlib.Path(args.corpus)
    table: dict[str, list[float]] = {"cycle": [], "fragment": [], "wrong length": []}
    print(f"closure threshold CYCLE_CLOSURE = {CYCLE_CLOSURE} (a candidate above it is no cycle)")
    print(f"  {'clip (excerpt: first frame, strides)':44s} {'n':>5s}  {'path, no test':13s} "
          f"{'candidate':>17s} {'closure':>8s}  path with the test")
    print(" whole corpus clips (a cycle where auto finds one)")
    for path in sorted(corpus.glob("*.bvh")):
        m = motioncore.read_bvh(path)
        if m.n_frames >= 8:
            _line(path.name[:44], m, "cycle", table)
    for kind, fractions in (("cycle", CYCLES), ("fragment", FRAGMENTS)):
        print(f" excerpts of {'1.05 strides or more' if kind == 'cycle' else 'under one stride'}")
        for name, stride in STRIDES.items():
            m = motioncore.read_bvh(corpus / name)
            for fraction in fractions:
                n = int(round(fraction * stride))
                for s in STARTS[name]:
                    if s + n <= m.n_frames and n >= 8:
                        _line(f"{name[:26]} {s}+{fraction:.2f}", m.with_data(m.data[:, s : s + n]),
                              kind, table, stride)
    real, parts = np.array(table["cycle"]), np.array(table["fragment"])
    print(f"largest closure of a whole clip or an excerpt of ≥ 1.05 strides: {real.max():.3f} "
          f"(of {real.size} candidates); smallest of a part of a stride: {parts.min():.3f} "
          f"(of {parts.size}); threshold {CYCLE_CLOSURE}")
    wrong = table["wrong length"]
    if wrong:
        print(f"excerpts of ≥ 1.05 strides whose candidate is over 0.15 stride off a whole number "
              f"of strides: {len(wrong)}, closures {', '.join(f'{c:.3f}' for c in sorted(wrong))}")


if __name__ == "__main__":
    main()
