"""Which windows carry a cell's skeleton period track (the pose bench's ``ptrack`` column).

    .venv/bin/python bench/ptrack_windows.py pfnn_LocomotionFlat09_000_jog_run_walk 3.3
    .venv/bin/python bench/ptrack_windows.py pfnn_NewCaptures10_000_walk 0.5 --method lct

The figure (GUIDE, :func:`motioncore.pose_quality.pose_figures`) is the median
over coordinates of each coordinate's median |P_y(t) / P_x(t / s) − 1|, read
only where both 2.5-s windows show a period (YIN's ``d'`` under 0.3, the lag
not the last searched). On a capture that changes pace most windows show none,
so a cell can be decided by a few input windows. This prints every scored
(coordinate, window) pair of the output beside the same for the bench's
no-fault reference (the input's own whole cycles, left-foot swing to swing,
repeated or skipped: ``pose_ptrack_reference``): the output window's centre
(frames), the input frame it shows there (its nearest pose), the input window
it is scored against, both periods and their ratio; then, per input window
that any pair reads, the input's stride there by forward kinematics (left-foot
swings counted over the same 2.5 s), an estimator that is not YIN's.
Needs ../shared/corpus.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
CORPUS = ROOT.parent / "shared" / "corpus"

from motioncore import read_bvh, retime  # noqa: E402
from motioncore.pose_quality import (N_COORDINATES, TRACK_WINDOW_S, PoseClip, _coordinate_tracks,  # noqa: E402
                                     period_track_errors, pose_clip, pose_figures)
from pose_ptrack_reference import left_foot_cycles, whole_cycle_frames  # noqa: E402
from retime_quality_pose import _trimmed  # noqa: E402


def coordinate_names(x: PoseClip) -> list[str]:
    """The figure's coordinates (the input's most-moving, rank order) by point
    and heading-frame axis, e.g. ``LeftFoot z``."""
    flat = x.local.reshape(x.n_frames, -1)
    return [f"{x.kin.names[c // 3]} {'xyz'[c % 3]}" for c in np.argsort(-flat.std(0))[:N_COORDINATES]]


def scored_pairs(x: PoseClip, y: PoseClip, factor: float) -> list[tuple[int, float, float, float, float]]:
    """(coordinate rank, output window centre, input window centre, P_y, P_x)
    of every pair the figure reads.

    The figure's own pairing, :func:`motioncore.pose_quality.period_track_errors`,
    returns only each pair's error, so the windows come from the core's tracks
    (``_coordinate_tracks``) and the output window's time-matched input window
    (the nearest centre to ``t / factor``). Each coordinate's pairs must give
    exactly the core's errors, or this stops: the listing is the core's pairing,
    checked, not a copy that could drift from it."""
    fx, fy = x.local.reshape(x.n_frames, -1), y.local.reshape(y.n_frames, -1)
    keep = np.argsort(-fx.std(0))[:N_COORDINATES]
    cx, px = _coordinate_tracks(fx[:, keep].T, x.fps)
    cy, py = _coordinate_tracks(fy[:, keep].T, x.fps)
    core = period_track_errors(fx[:, keep].T, fy[:, keep].T, x.fps, factor)
    if not len(cx) or not len(cy):
        return []
    matched = np.abs(cx[None, :] - (cy / factor)[:, None]).argmin(axis=1)
    pairs = []
    for row in range(len(keep)):
        read = [w for w in range(len(cy)) if cx[0] <= cy[w] / factor <= cx[-1]
                and np.isfinite(py[row, w] / px[row, matched[w]])]
        mine = [abs(py[row, w] / px[row, matched[w]] - 1.0) for w in read]
        if not np.array_equal(np.asarray(mine), core[row]):
            raise SystemExit(f"coordinate {row}: these windows do not give period_track_errors' pairs; "
                             "the core's pairing changed: follow it here")
        pairs += [(row, float(cy[w]), float(cx[matched[w]]), float(py[row, w]), float(px[row, matched[w]]))
                  for w in read]
    return pairs


def nearest_input_frame(x: PoseClip, y: PoseClip, frame: int) -> int:
    """The input frame whose heading-frame pose is nearest output frame ``frame``'s."""
    fx, fy = x.local.reshape(x.n_frames, -1), y.local.reshape(y.n_frames, -1)
    return int(np.argmin(((fx - fy[frame]) ** 2).sum(axis=1)))


def foot_stride(x: PoseClip, centre: float) -> float:
    """The input's left-foot stride (frames) over the 2.5-s window at ``centre``:
    the window over the swings counted in it; NaN with fewer than two swings about it."""
    borders = left_foot_cycles(x.kin)
    if borders is None:
        return float("nan")
    swings = borders[1:-1].astype(np.float64)
    half = 0.5 * TRACK_WINDOW_S * x.fps
    count = np.interp([centre - half, centre + half], swings, np.arange(swings.size),
                      left=np.nan, right=np.nan)
    return float(2 * half / (count[1] - count[0])) if np.all(np.isfinite(count)) and count[1] > count[0] \
        else float("nan")


def report(label: str, x: PoseClip, y: PoseClip, factor: float) -> set[float]:
    pairs = scored_pairs(x, y, factor)
    figure = pose_figures(x, y, factor, with_novelty=False)["ptrack_skel"]
    print(f"\n  {label}: skeleton period track {figure:.3f} on {len(pairs)} (coordinate, window) pairs")
    print(f"  {'coord':>5s} {'out centre':>10s} {'shows':>6s} {'in centre':>9s} {'P out':>7s} {'P in':>7s} "
          f"{'ratio':>6s}")
    per: dict[int, list[float]] = {}
    for row, out_c, in_c, p_out, p_in in pairs:
        per.setdefault(row, []).append(abs(p_out / p_in - 1.0))
        print(f"  {row:5d} {out_c:10.0f} {nearest_input_frame(x, y, int(out_c)):6d} {in_c:9.0f} "
              f"{p_out:7.1f} {p_in:7.1f} {p_out / p_in:6.3f}")
    names = coordinate_names(x)
    print("  per coordinate (median |ratio - 1|, pairs): "
          + ", ".join(f"{row} {names[row]}: {np.median(v):.3f} ({len(v)})" for row, v in sorted(per.items())))
    return {in_c for _, _, in_c, _, _ in pairs}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip", help="a corpus file's name without .bvh")
    parser.add_argument("factor", type=float)
    parser.add_argument("--method", default="auto")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"no corpus at {CORPUS}: nothing to measure")
        return 0
    warnings.simplefilter("ignore")
    motion, notes = _trimmed(read_bvh(CORPUS / f"{args.clip}.bvh"))
    x = pose_clip(motion)
    result = retime(motion, factor=args.factor, method=args.method)
    print(f"  {args.clip} x{args.factor:g} open, {args.method} (ran {result.report.path}); "
          f"{motion.n_frames} frames at {x.fps:.0f} fps{'; ' + '; '.join(notes) if notes else ''}")
    windows = report(f"{args.method}", x, pose_clip(motion, result.data), args.factor)
    borders = left_foot_cycles(x.kin)
    if borders is not None:
        frames = whole_cycle_frames(borders, args.factor)
        if frames.size >= 2:
            windows |= report("no-fault reference (whole input cycles)", x,
                              pose_clip(motion, motion.data[:, frames]), args.factor)
    print("\n  input windows read, the input's left-foot stride there (frames, swings counted over 2.5 s): "
          + ", ".join(f"{c:.0f}: {foot_stride(x, c):.1f}" for c in sorted(windows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
