"""Pose-space figures of a frame-rate change, by the yardstick, at each side's own rate.

    .venv/bin/python bench/frame_rate_pose.py            # the clips below (needs ../shared)

The yardstick's command line (``posemetrics.py in.bvh out.bvh``) reads both
files at the *input's* rate and compares frame steps, so a 30 fps output of a
120 fps input reads as a 4x slow-down there. This script runs the yardstick's
own functions (imported from ``../shared/yardstick``, not copied) with each
motion's own fps and prints the rate-free figures:

- novelty: RMS joint distance of each output pose to the nearest input pose,
  in input frame steps, over the input's cycle spread (median / p99);
- foot slide, root speed and turn rate ratios (output / input, each per second
  at its own rate);
- period track: windowed YIN (2.5 s windows) in *seconds*, output window at t
  against the input's at t / s (s = the duration ratio), median |ratio - 1|
  per coordinate, then the median;
- peak speed ratio: max |dy/dt| / max |dx/dt| of the 24 joint coordinates that
  move most (the rate-free form of the jump ratio), median over them;
- nov_max: the largest novelty (one in-between pose across a capture's reset
  is one frame of a thousand: p99 does not see it);
- jump: the output's largest pose step over the input's (the yardstick's RMS
  joint step in the heading frame). Where a capture jumps (a bind pose frame
  0, a reset into a held pose) that step is the jump: kept a jump, ~1 at any
  rate; split by an in-between frame, ~0.5. Elsewhere it is a frame step, so
  it grows as the rate falls (120 -> 30: up to 4).

Clips with end segments (``motioncore.clip_ends``) get a third line, "whole":
the motion resampled whole (``ends=None``), as before the ends were kept apart.

Beside ours, the naive baseline: each Euler channel interpolated linearly
(``np.interp``), as a spreadsheet or a per-channel resampler does.

Reading the figures: at a whole ratio (120 -> 30 or 60, 60 -> 30) every output
frame *is* an input frame (novelty 0), so a foot slide or peak speed ratio
below 1 there is the figure's own rate dependence (the jitter of a planted foot
or a peak, measured over a 2-4x longer step), not a change of the motion.
Raising the rate, half the output frames lie between input frames: the
median novelty sits on that boundary and means little; read p99.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
YARDSTICK = ROOT.parent / "shared" / "yardstick"
CORPUS = ROOT.parent / "shared" / "corpus"

from motioncore import Motion, read_bvh, retime  # noqa: E402
from motioncore.clip_ends import ClipEnds  # noqa: E402
from motioncore.frame_rate import apply_frame_rate, nominal_fps, plan_frame_rate, resample_frame_rate  # noqa: E402


def _yardstick():
    sys.path.insert(0, str(YARDSTICK))
    import posemetrics  # noqa: PLC0415

    return posemetrics


def euler_lerp(motion: Motion, fps: float) -> Motion:
    """The naive baseline: every channel (Euler angles too) by np.interp at the new instants."""
    rate = nominal_fps(motion.frame_time)
    n_out = max(1, round(motion.n_frames * fps / rate))
    pos = np.minimum(np.arange(n_out) * rate / fps, motion.n_frames - 1)
    grid = np.arange(motion.n_frames)
    data = np.stack([np.interp(pos, grid, row) for row in motion.data])
    return motion.with_data(data, frame_time=1.0 / fps)


def figures(pm, skel: dict, x: Motion, y: Motion) -> dict[str, float]:
    fx, fy = nominal_fps(x.frame_time), nominal_fps(y.frame_time)
    s = (y.n_frames / fy) / (x.n_frames / fx)  # the duration ratio
    Px, Py = pm.fk(skel, x.data), pm.fk(skel, y.data)
    Lx, Ly = pm.local_positions(skel, Px), pm.local_positions(skel, Py)
    nov = pm.pose_novelty(Lx, Ly, stride=max(1, len(Ly) // 1500)) / pm.cycle_spread(Lx, fx)
    out = {"frames": y.n_frames, "dur_ratio": s,
           "nov_med": float(np.median(nov)), "nov_p99": float(np.percentile(nov, 99)),
           "nov_max": float(nov.max()), "jump": float(pm._steps(Ly).max() / pm._steps(Lx).max())}
    a, b = pm.foot_slide(Px, skel, fx), pm.foot_slide(Py, skel, fy)
    out["foot_slide"] = b / a if a > 0 else float("nan")
    a, b = pm.pelvis_speed(skel, Px, fx), pm.pelvis_speed(skel, Py, fy)
    out["root_speed"] = b / a if a > 1e-6 else float("nan")
    a, b = pm.turn_rate(skel, Px, fx), pm.turn_rate(skel, Py, fy)
    out["turn_rate"] = b / a if a > 5.0 else float("nan")
    rng = Lx.reshape(len(Lx), -1).std(0)
    keep = np.argsort(-rng)[:24]
    sx, sy = Lx.reshape(len(Lx), -1)[:, keep].T, Ly.reshape(len(Ly), -1)[:, keep].T
    out["peak_speed"] = float(np.median([np.abs(np.diff(v)).max() * fy / (np.abs(np.diff(u)).max() * fx)
                                         for u, v in zip(sx, sy)]))
    per_coord = []
    for u, v in zip(sx, sy):
        cx, px = pm._period_track(u, fx)
        cy, py = pm._period_track(v, fy)
        if not len(cx) or not np.isfinite(px).any():
            continue
        tx, ty = cx / fx, cy / fy  # window centres, s
        errs = []
        for t, p in zip(ty, py):
            src = t / s
            if not np.isfinite(p) or src < tx[0] or src > tx[-1]:
                continue
            k = int(np.argmin(np.abs(tx - src)))
            if np.isfinite(px[k]):
                errs.append(abs((p / fy) / (px[k] / fx) - 1))
        if errs:
            per_coord.append(np.median(errs))
    out["ptrack"] = float(np.median(per_coord)) if per_coord else float("nan")
    return out


COLUMNS = ("frames", "dur_ratio", "nov_med", "nov_p99", "nov_max", "jump", "foot_slide", "root_speed", "turn_rate",
           "peak_speed", "ptrack")


def row(label: str, f: dict[str, float]) -> str:
    cells = [f"{f['frames']:>6d}"] + [f"{f[c]:>10.4f}" for c in COLUMNS[1:]]
    return f"{label:<44}" + "".join(cells)


CASES = [  # (clip, output fps)
    ("cmu_12_01_walk", 30), ("cmu_12_01_walk", 60), ("cmu_12_01_walk", 50),
    ("pfnn_NewCaptures10_000_walk", 30), ("pfnn_NewCaptures10_000_walk", 60),
    ("pfnn_LocomotionFlat04_000_jog", 30), ("pfnn_LocomotionFlat04_000_jog", 60), ("pfnn_LocomotionFlat04_000_jog", 50),
    ("pfnn_LocomotionFlat09_000_jog_run_walk", 30), ("pfnn_LocomotionFlat09_000_jog_run_walk", 60),
    ("mixamo_walk_in_circle_60fps", 30), ("mixamo_walk_in_circle_60fps", 120), ("mixamo_walk_in_circle_60fps", 24),
    # End segments: a pose held after a capture reset (Flat04 above: its last 96
    # frames), a bind pose frame 0 (the CMU cgspeed clips, cmu_12_01_walk above).
    ("cmu_08_01_walk_cgspeed_dme", 30),
    ("cmu_08_01_walk_cgspeed_dme", 50), ("cmu_08_01_walk_cgspeed_dme", 60),
]
RETIMES = [("cmu_12_01_walk", 2.0, 30), ("pfnn_NewCaptures10_000_walk", 2.0, 30),
           ("mixamo_walk_in_circle_60fps", 2.0, 30)] + [
    (clip, 2.0, fps) for clip in ("pfnn_LocomotionFlat04_000_jog", "cmu_08_01_walk_cgspeed_dme") for fps in (30, 50, 60)]


def main() -> None:
    if not (YARDSTICK / "posemetrics.py").is_file() or not CORPUS.is_dir():
        raise SystemExit(f"needs the yardstick at {YARDSTICK} and the corpus at {CORPUS}")
    pm = _yardstick()
    print(f"{'case':<44}{'frames':>6}" + "".join(f"{c:>10}" for c in COLUMNS[1:]))
    for clip, fps in CASES:
        path = CORPUS / f"{clip}.bvh"
        skel, x = pm.read_skeleton(str(path)), read_bvh(path)
        plan = plan_frame_rate(x, fps=fps)
        print(row(f"{clip} {nominal_fps(x.frame_time):g}->{fps} ours", figures(pm, skel, x, apply_frame_rate(x, plan))))
        if plan.ends is not None:
            print(row(f"{'':<{len(clip)}} {'':>7} whole", figures(pm, skel, x, resample_frame_rate(x, fps=fps, ends=None))))
        print(row(f"{'':<{len(clip)}} {'':>7} euler lerp", figures(pm, skel, x, euler_lerp(x, fps))))
    for clip, factor, fps in RETIMES:
        path = CORPUS / f"{clip}.bvh"
        skel, x = pm.read_skeleton(str(path)), read_bvh(path)
        result = retime(x, factor=factor)
        alone = result.motion
        print(row(f"{clip} retime x{factor:g}", figures(pm, skel, x, alone)))
        # as the service does: the end segments where the retime kept them
        print(row(f"{clip} retime x{factor:g} + fps {fps}",
                  figures(pm, skel, x, resample_frame_rate(alone, fps=fps, ends=result.ends))))
        if isinstance(result.ends, ClipEnds):
            print(row(f"{clip} retime x{factor:g} + fps {fps} whole",
                      figures(pm, skel, x, resample_frame_rate(alone, fps=fps, ends=None))))


if __name__ == "__main__":
    main()
