"""The period track of detect_cycles against gait cycles labelled from foot contacts.

The issue's held-out footstep labels are not available here, so the labels are
built from forward kinematics (``motioncore.kinematics.stride_labels``): a
stride is the time from one swing of a foot to its next (one gait cycle, two
steps), kept where the other foot swings once in between. Each label is
scored as ``|P_track(centre) / stride − 1|`` (the track linearly interpolated
between its points), and also against the *local* label, the median of the
strides of both feet centred within ±0.75 stride (real strides differ from
one another by several percent: the single-stride figure holds that spread).

A clip holding under two of its strides is printed but not pooled (no
autocorrelation can see a period there; the GUIDE does not score it either).

Tracks printed side by side, all from the same run:

- ``ours``      ``detect_cycles(motion).track`` (the default: adaptive windows);
- ``fixed``     the fixed-window track as it was before (``track_window_frames``
  set to the old default, 3.5 periods when cyclic, at least 3 s);
- ``yin-pose``  plain windowed YIN on the pose signal (joint positions in the
  root's heading frame, 2.5-s windows, 0.25-s hop, the median over the 24
  coordinates that move most; GUIDE's period-track estimator).

Run:  .venv/bin/python bench/period_track.py [--corpus DIR] [--clips a,b]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from motioncore import detect_cycles, read_bvh
from motioncore.kinematics import forward_kinematics, heading_frame_positions, stride_labels
from motioncore.quality import yin_period

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CORPUS = Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus"))
GOAL = {"median": 0.05, "p90": 0.15}


def locomotion_clips(corpus: Path) -> list[str]:
    """MANIFEST clips whose motion type says walk, run or jog."""
    with open(corpus / "MANIFEST.tsv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    return [r["local_file"] for r in rows
            if any(w in r["motion_type"].split("(")[0].lower() for w in ("walk", "run", "jog"))]


def old_window(motion) -> int:
    """The track window detect_cycles used by default before the adaptive track."""
    a = detect_cycles(motion, track=False, per_channel=False)
    base = 3.5 * a.period_frames if math.isfinite(a.period_frames) and a.is_cyclic else 0.0
    return int(round(max(base, 3.0 * motion.fps)))


def yin_pose_track(motion, kin, *, window_s: float = 2.5, hop_s: float = 0.25
                   ) -> tuple[np.ndarray, np.ndarray]:
    local = heading_frame_positions(kin).reshape(kin.n_frames, -1)
    keep = np.argsort(-local.std(axis=0))[:24]
    x = local[:, keep].T
    w, h = int(window_s * motion.fps), max(1, int(hop_s * motion.fps))
    frames, periods = [], []
    for a in range(0, max(1, x.shape[1] - w + 1), h):
        seg = x[:, a:a + w]
        if seg.shape[1] < w:
            break
        p = yin_period(seg, min_period=max(2.0, 0.1 * motion.fps), max_period=w / 2.0).period_frames
        frames.append(a + (w - 1) / 2)
        periods.append(float(np.nanmedian(p)) if np.isfinite(p).any() else np.nan)
    return np.array(frames), np.array(periods)


def track_arrays(track) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([p.frame for p in track], dtype=float),
            np.array([p.period_frames for p in track], dtype=float))


def errors(frames: np.ndarray, periods: np.ndarray, labels: np.ndarray, reference: np.ndarray
           ) -> np.ndarray:
    ok = np.isfinite(periods)
    if ok.sum() == 0:
        return np.full(len(labels), np.nan)
    at = np.interp(labels[:, 0], frames[ok], periods[ok])
    return np.abs(at / reference - 1.0)


def local_reference(labels: np.ndarray) -> np.ndarray:
    out = np.empty(len(labels))
    for i, (c, s, _) in enumerate(labels):
        near = np.abs(labels[:, 0] - c) <= 0.75 * s
        out[i] = np.median(labels[near, 1])
    return out


def _stats(e: np.ndarray) -> str:
    e = e[np.isfinite(e)]
    if e.size == 0:
        return f"{'n/a':>13s}"
    return f"{np.median(e):6.3f}/{np.percentile(e, 90):6.3f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--clips", default="", help="comma-separated names (default: every walk/run/jog)")
    args = parser.parse_args(argv)
    if not (args.corpus / "MANIFEST.tsv").is_file():
        print(f"corpus not found at {args.corpus}: nothing to measure")
        return 0
    warnings.simplefilter("ignore")
    names = [c.strip() + ("" if c.strip().endswith(".bvh") else ".bvh")
             for c in args.clips.split(",") if c.strip()] or locomotion_clips(args.corpus)
    methods = ("ours", "fixed", "yin-pose")
    pooled = {m: {"stride": [], "local": []} for m in methods}
    seconds = {m: 0.0 for m in methods}
    print("period track vs FK stride labels: |P_track / stride − 1|, median/p90 "
          "(per stride | against the local median stride)")
    print(f"{'clip':42s} {'labels':>6s}  " + "  ".join(f"{m:>29s}" for m in methods))
    for name in names:
        motion = read_bvh(args.corpus / name)
        kin = forward_kinematics(motion)
        labels = stride_labels(kin)
        if len(labels) == 0:
            print(f"{name[:-4]:42s} {0:6d}  (no stride with both feet alternating: not scored)")
            continue
        ref_local = local_reference(labels)
        short = motion.n_frames < 2.0 * np.median(labels[:, 1])
        cells = []
        for m in methods:
            t0 = time.perf_counter()
            if m == "ours":
                fr, pe = track_arrays(detect_cycles(motion, per_channel=False).track)
            elif m == "fixed":
                fr, pe = track_arrays(detect_cycles(motion, per_channel=False,
                                                    track_window_frames=old_window(motion)).track)
            else:
                fr, pe = yin_pose_track(motion, kin)
            seconds[m] += time.perf_counter() - t0
            e1, e2 = errors(fr, pe, labels, labels[:, 1]), errors(fr, pe, labels, ref_local)
            if not short:
                pooled[m]["stride"].append(e1)
                pooled[m]["local"].append(e2)
            cells.append(f"{_stats(e1)} | {_stats(e2)}")
        print(f"{name[:-4]:42s} {len(labels):6d}  " + "  ".join(f"{c:>29s}" for c in cells)
              + ("  (under 2 strides: not pooled)" if short else ""))
    print(f"{'pooled':42s} {'':6s}  " + "  ".join(
        f"{_stats(np.concatenate(pooled[m]['stride']))} | {_stats(np.concatenate(pooled[m]['local']))}"
        for m in methods))
    print(f"goal (issue 12): median ≤ {GOAL['median']}, p90 ≤ {GOAL['p90']}")
    for m in methods:
        for kind in ("stride", "local"):
            e = np.concatenate(pooled[m][kind])
            e = e[np.isfinite(e)]
            med, p90 = float(np.median(e)), float(np.percentile(e, 90))
            verdict = "PASS" if med <= GOAL["median"] and p90 <= GOAL["p90"] else "FAIL"
            print(f"  {m:9s} vs {kind:6s} labels: median {med:.3f}, p90 {p90:.3f}  {verdict}")
    print("seconds: " + ", ".join(f"{m} {s:.2f}" for m, s in seconds.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
