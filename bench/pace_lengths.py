"""A pace-changing take retimed at the lengths a user asks: the pose bars per cell, ours beside a baseline.

    .venv/bin/python bench/pace_lengths.py                          # ours only
    .venv/bin/python bench/pace_lengths.py --code /tmp/base-pace14  # beside another checkout's motioncore
    .venv/bin/python bench/pace_lengths.py --clips Flat09 --specs 4s 9.5s --whole

(``mkdir /tmp/base-pace14 && git archive main | tar -x -C /tmp/base-pace14``.)
The bench's pose section (``bench/retime_quality.py --section pose``) scores
×0.5, ×2 and ×3.3; a user asks for other lengths (issue 12, a user's
walkthrough, defect D1). Per PFNN clip (Flat09 stand → jog → run → stand →
walk, Flat04 jog, NewCaptures10 walk) and per length (4 s, 9.5 s as
``duration_s``; ×0.7 … ×7.9 as ``factor``), ``method="auto"`` open, scored by
``motioncore.pose_quality`` against the issue's per-cell bars: novelty
median ≤ 0.5 / p99 ≤ 1.5, slide ≤ 2, speed within 3%, turn within 5%, jump p90
≤ 1.3, accel p90 ≤ 2, overshoot p90 ≤ 0.02, period track ≤ 0.05 (the per-cell
reading a walkthrough applies; NaN where either clip holds under 3 cycles).
Inputs are trimmed as the pose bench trims them (``retime_quality.trimmed``:
a leading T-pose frame, the Flat04 jog's frozen tail) unless ``--whole``.
Spectral and envelope figures are not bars here (the yardstick's envelope
fails on exact copies: defect D7). Needs ../shared.
"""

from __future__ import annotations

import argparse
import importlib
import math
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
from retime_speed import describe, load_checkout  # noqa: E402

CLIPS = {"Flat09": "pfnn_LocomotionFlat09_000_jog_run_walk", "Flat04": "pfnn_LocomotionFlat04_000_jog",
         "NC10": "pfnn_NewCaptures10_000_walk"}
SPECS = ("4s", "9.5s", "0.7", "1.3", "1.5", "2.5", "5", "7.9")
# (figure, its label, the test a cell passes)
BARS = (("nov_med", "nov", lambda v: v <= 0.5), ("nov_p99", "nov99", lambda v: v <= 1.5),
        ("slide", "slide", lambda v: v <= 2.0), ("speed", "speed", lambda v: abs(v - 1) <= 0.03),
        ("turn", "turn", lambda v: abs(v - 1) <= 0.05), ("jump", "jump90", lambda v: v <= 1.3),
        ("accel", "acc90", lambda v: v <= 2.0), ("over", "over90", lambda v: v <= 0.02),
        ("ptrack", "ptrack", lambda v: v <= 0.05))


def length_arguments(spec: str) -> dict[str, float]:
    """``"4s"`` → duration_s=4; ``"1.3"`` → factor=1.3."""
    return {"duration_s": float(spec[:-1])} if spec.endswith("s") else {"factor": float(spec)}


def cell_figures(mod, motion, spec: str) -> tuple[dict[str, float], str, float]:
    """One cell: the figures the bars read, what ran (method/path, cadence) and its CPU seconds."""
    t0 = time.process_time()
    res = mod.retime(motion, method="auto", **length_arguments(spec))
    took = time.process_time() - t0
    pq = importlib.import_module(f"{mod.__name__}.pose_quality")
    x = pq.pose_clip(motion)
    y = pq.pose_clip(motion, res.data)
    fig = pq.pose_figures(x, y, res.data.shape[1] / motion.n_frames)

    def p(key, q):
        a = np.asarray(fig[key], dtype=float).ravel()
        a = a[np.isfinite(a)]
        return float(np.percentile(a, q)) if a.size else float("nan")

    out = {"nov_med": p("novelty_rel", 50), "nov_p99": p("novelty_rel", 99),
           "slide": float(fig["foot_slide_ratio"]), "speed": float(fig["root_speed_ratio"]),
           "turn": float(fig["turn_rate_ratio"]), "jump": p("jump_ratio", 90), "accel": p("accel_ratio", 90),
           "over": p("overshoot", 90), "ptrack": float(fig["ptrack_skel"])}
    ran = f"{res.report.method}/{res.report.path}"
    return out, ran, took


def failing(fig: dict[str, float]) -> list[str]:
    return [label for key, label, ok in BARS if math.isfinite(fig[key]) and not ok(fig[key])]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--code", type=Path, help="also run this checkout's motioncore (the baseline)")
    parser.add_argument("--clips", nargs="+", default=list(CLIPS), choices=list(CLIPS))
    parser.add_argument("--specs", nargs="+", default=list(SPECS),
                        help="lengths: '4s' is duration_s=4, '1.3' is factor=1.3")
    parser.add_argument("--whole", action="store_true", help="the files as they are (not trimmed)")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"no corpus at {CORPUS}: nothing to measure")
        return 0
    from retime_quality import trimmed

    warnings.simplefilter("ignore")
    runs = [("ours", motioncore)] + ([("baseline", load_checkout(args.code.resolve()))] if args.code else [])
    inputs = "whole files" if args.whole else "trimmed as the pose bench trims them"
    print(f"  baseline: {describe(args.code) if args.code else 'none'}; inputs: {inputs}; method auto, open")
    head = " ".join(f"{label:>6s}" for _, label, _ in BARS)
    print(f"  {'clip':6s} {'len':>5s} {'run':8s} {head}  {'cpu s':>5s}  {'ran':24s} fails")
    tally = {label: [0, 0] for label, _ in runs}
    for clip in args.clips:
        for spec in args.specs:
            ours = motioncore.read_bvh(CORPUS / f"{CLIPS[clip]}.bvh")
            first, stop = 0, ours.n_frames
            if not args.whole:  # (trimmed by ours, the same frames cut from each checkout's Motion)
                cut = trimmed(ours)[0]
                first = 1 if not np.array_equal(cut.data[:, 0], ours.data[:, 0]) else 0
                stop = first + cut.n_frames
            for label, mod in runs:
                motion = mod.read_bvh(CORPUS / f"{CLIPS[clip]}.bvh")
                motion = motion.with_data(motion.data[:, first:stop])
                try:
                    fig, ran, took = cell_figures(mod, motion, spec)
                except ValueError as exc:  # a length outside the factors accepted
                    print(f"  {clip:6s} {spec:>5s} {label:8s} refused: {exc}")
                    continue
                bad = failing(fig)
                tally[label][0] += 1
                tally[label][1] += bool(bad)
                row = " ".join(f"{fig[key]:6.3f}" if math.isfinite(fig[key]) else f"{'—':>6s}"
                               for key, _, _ in BARS)
                print(f"  {clip:6s} {spec:>5s} {label:8s} {row}  {took:5.2f}  {ran:24s} "
                      f"{' '.join(bad) if bad else 'pass'}", flush=True)
    for label, (cells, bad) in tally.items():
        print(f"  {label}: {bad} of {cells} cells fail a bar")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
