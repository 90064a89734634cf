"""Planted feet: keep a retimed clip's stance feet where they landed.

A retime mixes cycles (LCT blocks, harmonic texture). Where the mixed cycles
do not put their feet down at the same phase, the pose is blended across a
block fold while the root's velocity is blended as a velocity, so a stance
foot moves by the difference between the two cycles' foot positions; and
where a block is not a whole stride, the blended legs sweep back a little
slower or faster than the root travels. Either way the stance foot slides.
Two corrections, the least invasive first:

1. **The root's horizontal path** (the ROOT's X and Z position channels):
   while a foot point is planted, the root's step is corrected by minus that
   point's step, so the point does not move. Poses relative to the root
   (novelty, jumps, overshoot), the heading and the turning rate are
   untouched. Bounded (open clips): the root's mean speed stays within
   :data:`MAX_SPEED_CHANGE` of the input's (times the retime's own speed
   scale), or no further from it than before; beyond that, the correction's
   slow part (its drift over a second: legs that sweep too little) is given
   back where no foot is near the ground (a jog's flight), evenly on a walk.
   Loop mode: the steps are taken on the circle (the last frame leads to the
   first) and what the planted steps took is given back where nothing is
   planted, in the root's heading frame, so the loop's per-cycle travel in
   that frame is kept (:func:`_loop_correction`).
2. **Two-bone leg IK** (hip, knee, ankle) for what the root could not take,
   only when the root's correction leaves the output's feet sliding more than
   the input's own (one figure for the whole output: all legs or none) (:func:`_planted_share`, stance speed over fast speed; else the IK
   would pin the legs harder than the input pins its feet, bending hips and
   knees off the input's poses for nothing the input has):
   each stance foot is shifted horizontally onto its contact's anchor (the
   run's weighted mean position; a run at either end of the clip anchors
   there, so the first frame and a loop's seam are kept), its orientation
   kept so the toes follow, by turning the hip and bending the knee in its
   plane. The shift is capped at :data:`MAX_LEG_SHIFT` of the leg, a knee
   bends by at most about :data:`MAX_KNEE_DEG`, and the shift is low-passed
   until it accelerates the foot by at most :data:`IK_ACCEL_SHARE` of the
   input's peak foot acceleration.

- **Contacts** come from the output's own forward kinematics, by the rule the
  pose-space yardstick uses for "near its lowest" (within 15% of the point's
  height range above its 5th percentile) plus a speed gate (below a quarter
  of its 95th-percentile speed, a soft ramp up to a half; the IK's, slower).
  The output is what must be planted: the input's contacts carried through a
  time map would need a map for every path (the harmonic path synthesises,
  it has none), and on a blend of two cycles the two sources' contacts
  disagree. Weights are soft and smoothed, so both corrections blend in and
  out at a touch-down or a lift-off; in double support the root takes the
  weighted mean of what each planted point asks.
- **Not run** where the input's own feet are not planted (an in-place walk
  whose feet slide back under a still root: planting them would make it
  travel): the input's median stance speed must be under
  :data:`PLANTED_SHARE` of its feet's 95th-percentile speed.

:func:`plant_feet` returns the corrected channels and a :class:`FootPlanting`
saying what ran.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from .kinematics import (_FOOT_WORDS, Foot, Kinematics, chain_pose, chain_positions, cross3,
                         find_feet, rotate_by_quat)
from .motion import Motion, ROTATION_CHANNELS
from .pose_signals import euler_from_quat, quat_conj, quat_mul
from .rotations import closest_euler_branch

__all__ = ["FeetInput", "FootPlanting", "analyse_feet", "plant_feet", "stance_weights"]

# A point is near its lowest within this share of its height range (the yardstick's 15%),
# and not at all beyond the second figure (the soft ramp in between).
LOW_SHARE = (0.15, 0.25)
# ... and slow below this share of its 95th-percentile speed, not at all beyond the second.
SLOW_SHARE = (0.25, 0.5)
# The leg IK holds a foot only where it is slower still (a foot still landing is
# not pulled back onto where it will stand).
IK_SLOW_SHARE = (0.1, 0.25)
# Contact weights are smoothed over this many seconds (a blend in and out).
SMOOTH_S = 0.05
# ... and, for the leg IK, over this many (a foot released gently).
IK_SMOOTH_S = 0.1
# The leg IK moves a foot by at most this share of the leg's length (hip to ankle) ...
MAX_LEG_SHIFT = 0.05
# ... and stretches a leg to at most this share of its length, and bends a knee by
# at most about this many degrees (the hip's swing does the rest).
STRAIGHT_SHARE = 0.98
MAX_KNEE_DEG = 4.0
# The leg IK's foot shift may accelerate a foot by at most this share of the
# input's largest foot acceleration (relative to the ROOT); it is low-passed until it does.
IK_ACCEL_SHARE = 0.75
# The input's feet are planted when their median speed near the ground is under this
# share of their 95th-percentile speed (the corpus walks and runs: 0.005–0.12; the Mixamo
# in-place walk, whose feet slide back under a still root: 0.50).
PLANTED_SHARE = 0.2
# Open clips: the correction may change the root's mean speed by at most this share.
MAX_SPEED_CHANGE = 0.02
# What the speed bound gives back goes to steps by their freedom (1 − the largest
# near-the-ground weight: a jog's flight) plus this floor (a walk is never free).
FREE_FLOOR = 0.02
# A loop's heading frame, where the feet's correction is given back, is smoothed over
# this many seconds (the yardstick reads turning over 1 s): a jog's root sways each step.
HEADING_SMOOTH_S = 1.0


@dataclass(frozen=True)
class FootPlanting:
    """What :func:`plant_feet` did.

    ``ran``: the root path was corrected; ``reason``: why not, or what ran;
    ``joint``: the joint whose X/Z position channels were corrected;
    ``contact_intervals``: planted runs found over all foot points;
    ``max_correction``: the largest horizontal offset applied (file units);
    ``speed_change``: the relative change of the root's mean speed;
    ``legs_pinned``: legs whose IK moved their foot; ``max_leg_shift``: the
    largest horizontal shift of a foot by IK (file units); ``loop``: the
    correction was a loop's, given back in the root's heading frame
    (:func:`_loop_correction`); ``pass_shift``: a loop's correction (x, z) of the
    frame after its last, by which each pass's world translation moves; ``ik_skipped``: why
    the leg IK did not run after the root's correction ("": it ran, or was not asked).
    """

    ran: bool
    reason: str
    joint: str | None = None
    contact_intervals: int = 0
    max_correction: float = 0.0
    speed_change: float = 0.0
    legs_pinned: int = 0
    max_leg_shift: float = 0.0
    loop: bool = False
    pass_shift: tuple[float, float] | None = None
    ik_skipped: str = ""

    def note(self, unit: str = "units") -> str:
        """One line for a report: the path taken, in words."""
        if not self.ran:
            return f"feet not planted: {self.reason}"
        return (f"feet planted: root path ({self.joint} X/Z) corrected on "
                f"{self.contact_intervals} contact intervals, max correction "
                f"{self.max_correction:.3g} {unit}, root speed changed by "
                f"{100 * self.speed_change:+.2f}%"
                + (" (a loop: what the planted steps took given back where nothing is planted, "
                   "in the root's heading frame, so the loop's travel per cycle is kept)"
                   if self.loop else "")
                + (f"; then {self.legs_pinned} stance legs held by two-bone IK, foot "
                   f"shifted by at most {self.max_leg_shift:.3g} {unit}"
                   if self.legs_pinned else "")
                + (f"; no leg IK: {self.ik_skipped}" if self.ik_skipped else ""))


def _percentiles(a: np.ndarray, qs: tuple[float, ...]) -> list[np.ndarray]:
    """``np.percentile(a, q, axis=0)`` for each q (numpy's default "linear"
    method, bit for bit: the same order statistics, one partition for all q,
    and numpy's own interpolation, ``a + (b − a)·γ``, or ``b − (b − a)·(1 − γ)``
    from γ = ½ on; NaN where a column holds one) without np.percentile's
    dispatch, which cost several times the partition on the feet stage's
    (n_frames, n_points) arrays, three times a warm retime."""
    n = a.shape[0]
    at = []
    for q in qs:
        v = (n - 1) * (q / 100.0)
        lo = n - 1 if v >= n - 1 else math.floor(v)
        at.append((v, lo, n - 1 if v >= n - 1 else lo + 1))
    # numpy's own kth (the ends, then each q's two neighbours): the same partition,
    # so even equal values of opposite zero sign land where they do in numpy
    part = np.partition(a, sorted({0, n - 1} | {i for _, lo, hi in at for i in (lo, hi)}), axis=0)
    nan = np.isnan(part[-1])
    out = []
    for v, lo, hi in at:
        below, above = part[lo], part[hi]
        gamma = v - lo if v < n - 1 else v - (n - 1)  # numpy's γ: against the index it reads
        diff = above - below
        r = below + diff * gamma if gamma < 0.5 else above - diff * (1 - gamma)
        if nan.any():
            r = np.where(nan, np.nan, r)
        out.append(r)
    return out


def _median(v: np.ndarray) -> float:
    """``float(np.median(v))`` of a 1-D array, bit for bit (numpy's partition and its
    mean of the middle two), without np.median's dispatch."""
    n = v.size
    half = n // 2
    part = np.partition(v, [half - 1, half, -1] if n % 2 == 0 else [half, -1])
    if np.isnan(part[-1]):
        return float("nan")
    # np.mean's sum starts from +0.0 (so a −0.0 median comes out +0.0, as numpy's)
    return float((0.0 + part[half - 1] + part[half]) / 2 if n % 2 == 0 else 0.0 + part[half])


def _ramp(value: np.ndarray, full: float | np.ndarray, none: float | np.ndarray) -> np.ndarray:
    """1 at or below ``full``, 0 at or above ``none``, linear between (thresholds
    broadcast against ``value``'s last axis)."""
    return np.clip((none - value) / np.maximum(none - full, 1e-12), 0.0, 1.0)


def stance_weights(positions: np.ndarray, fps: float, *, circular: bool = False,
                   slow_share: tuple[float, float] = SLOW_SHARE, lows: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Soft contact weights per step and the steps of each foot point.

    ``positions`` [shape=(n_frames, n_points, 3)] (world, +Y up). Returns
    ``weights`` [shape=(n_points, n_steps)] in [0, 1], ``steps``
    [shape=(n_points, n_steps, 2)] (x, z per frame) and ``lows`` (the height
    part of the weights alone: near the ground, slow or not); ``n_steps`` is
    ``n_frames − 1`` (open) or ``n_frames`` (circular: the last step leads to
    the first frame). ``lows``: that height part from an earlier call on the
    same heights (the points moved horizontally only), not made again.
    """
    smooth = max(1, int(round(SMOOTH_S * fps)))
    n_steps = positions.shape[0] - (0 if circular else 1)
    if not positions.shape[1]:
        return np.zeros((0, n_steps)), np.zeros((0, n_steps, 2)), np.zeros((0, n_steps))
    xz = positions[:, :, [0, 2]]
    d = xz[1:] - xz[:-1]  # (n - 1, points, 2): np.diff's steps, without its dispatch
    if circular:
        # The step from the last frame to the first is unknown in world axes (the
        # loop travels); the mean of its neighbours stands in for it.
        d = np.concatenate([d, 0.5 * (d[-1:] + d[:1])], axis=0)
    speed = np.hypot(d[..., 0], d[..., 1])
    v95 = np.maximum(_percentiles(speed, (95,))[0], 1e-12)
    low_step = _near_ground(positions[:, :, 1], circular) if lows is None else lows.T
    w = low_step * _ramp(speed, slow_share[0] * v95, slow_share[1] * v95)
    weights = uniform_filter1d(w, smooth, axis=0, mode="wrap" if circular else "nearest")
    return weights.T, d.transpose(1, 0, 2), low_step.T


def _near_ground(h: np.ndarray, circular: bool) -> np.ndarray:
    """:func:`stance_weights`' height part per step [shape=(n_steps, n_points)] from
    heights [shape=(n_frames, n_points)]: every point at once, time first (one
    percentile call, not one per point: np.percentile's overhead was a third of a
    warm retime's feet stage)."""
    lo, hi = _percentiles(h, (5, 95))
    span = np.maximum(hi - lo, 1e-12)
    low = _ramp(h - lo, LOW_SHARE[0] * span, LOW_SHARE[1] * span)
    return np.minimum(low, np.roll(low, -1, axis=0)) if circular else np.minimum(low[:-1], low[1:])


def _planted_share(positions: np.ndarray) -> float:
    """The median speed near the ground over the 95th-percentile speed, median over
    foot points [shape=(n_frames, n_points, 3)]: about 0.01–0.03 for planted feet;
    inf where no point stays near the ground for 6 frame steps (nothing to read)."""
    h = positions[:, :, 1]
    lo, hi = np.percentile(h, [5, 95], axis=0)
    low = h < lo + LOW_SHARE[0] * (hi - lo)
    both = low[1:] & low[:-1]
    d = np.diff(positions[:, :, [0, 2]], axis=0)
    speed = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    fast = np.percentile(speed, 95, axis=0)
    shares = [float(np.median(speed[both[:, k], k]) / max(fast[k], 1e-12))
              for k in range(positions.shape[1]) if both[:, k].sum() > 5]
    return float(np.median(shares)) if shares else float("inf")


def _peak_accelerations(positions: np.ndarray) -> np.ndarray:
    """Each foot point's largest horizontal acceleration relative to the ROOT in the
    input (units per frame², [shape=(n_points,)]; ``positions`` [shape=(n, 1 + k, 3)],
    the ROOT first): the leg IK adds at most :data:`IK_ACCEL_SHARE` of it."""
    rel = positions[:, 1:, :] - positions[:, :1, :]
    if rel.shape[0] < 3:
        return np.zeros(rel.shape[1])
    return np.linalg.norm(np.diff(rel[:, :, [0, 2]], 2, axis=0), axis=-1).max(axis=0)


def _feet(motion: Motion, named: list[int], named_positions: np.ndarray | None
          ) -> tuple[Foot, ...]:
    """The feet (:func:`motioncore.kinematics.find_feet`), found on a subsample of
    the input's frames: names decide, so only the joints whose names could be a
    foot's (``named``, posed on every frame in ``named_positions``
    [shape=(n_frames, len(named), 3)]) are read; all of them posed only when
    none is a foot (feet found by height)."""
    stride = max(1, motion.n_frames // 64)
    joints = motion.skeleton.joints  # type: ignore[union-attr]
    for candidates in (named, list(range(len(joints)))):
        if not candidates:
            continue
        positions = np.zeros((len(range(0, motion.n_frames, stride)), len(joints), 3))
        positions[:, candidates] = (named_positions[::stride] if candidates is named else
                                    chain_positions(motion, candidates, motion.data[:, ::stride]))
        kin = Kinematics(tuple(j.name for j in joints),
                         tuple(-1 if j.parent is None else j.parent for j in joints),
                         np.zeros(len(joints), dtype=bool), positions, motion.fps)
        feet = find_feet(kin)
        if not feet or feet[0].found_by == "name" or len(candidates) == len(joints):
            return feet
    return ()


def _frame_weights(step_weights: np.ndarray, circular: bool, fps: float) -> np.ndarray:
    """Per-frame contact weights [shape=(n_points, n_frames)] from per-step ones:
    a frame is as planted as the more planted of its two steps, then smoothed over
    :data:`IK_SMOOTH_S` (the IK blends in and out more gently than the root)."""
    w = step_weights
    if circular:
        frame = np.maximum(w, np.roll(w, 1, axis=1))
    else:
        frame = np.concatenate([w[:, :1], np.maximum(w[:, 1:], w[:, :-1]), w[:, -1:]], axis=1)
    size = max(1, int(round(IK_SMOOTH_S * fps)))
    return np.clip(uniform_filter1d(frame, size, axis=1, mode="wrap" if circular else "nearest"),
                   0.0, 1.0)


def _path_joint(motion: Motion) -> tuple[str, int, int] | None:
    """The joint whose world X/Z the correction moves, and its two rows: the
    skeleton's first ROOT, when it has X and Z position channels (a ROOT's
    positions are in world axes, so moving them moves the whole body)."""
    skeleton = motion.skeleton
    if skeleton is None or not skeleton.roots:
        return None
    root = skeleton.joints[skeleton.roots[0]]
    if "Xposition" not in root.channels or "Zposition" not in root.channels:
        return None
    return (root.name, motion.channel_index(f"{root.name}.Xposition"),
            motion.channel_index(f"{root.name}.Zposition"))


def _mean_speed(xz: np.ndarray) -> float:
    """The mean length of the steps of ``xz`` [shape=(n, 2)] (np.diff's steps and
    np.linalg.norm's sums, spelt out: four calls a warm retime)."""
    d = xz[1:] - xz[:-1]
    return float(np.sqrt(np.add.reduce(d * d, axis=1)).mean())


def _bounded(correction: np.ndarray, root_xz: np.ndarray, free: np.ndarray, fps: float,
             target_speed: float) -> np.ndarray:
    """The correction, with as much of its slow part (its drift over one second)
    given back as needed for the root's mean speed to stay within
    :data:`MAX_SPEED_CHANGE` of ``target_speed`` (units per frame; or no further
    from it than before the correction). What is given back goes where the
    feet are off the ground (``free`` per step, 0 to 1: a jog's flight), within
    each second, so the planted frames keep their correction; a walk, never
    off the ground, gets it back evenly."""
    base = _mean_speed(root_xz)
    if base <= 0 or target_speed <= 0:
        return correction
    allowed = max(MAX_SPEED_CHANGE, abs(base / target_speed - 1.0))

    def change(c: np.ndarray) -> float:
        return abs(_mean_speed(root_xz + c) / target_speed - 1.0)

    if change(correction) <= allowed:
        return correction
    window = max(1, int(round(fps)))
    slow = uniform_filter1d(correction, window, axis=0, mode="nearest")
    slow_step = slow[1:] - slow[:-1]
    share = free + FREE_FLOOR
    share = share / uniform_filter1d(share, window, mode="nearest")
    give = np.concatenate([np.zeros((1, 2)), np.cumsum(slow_step * share[:, None], axis=0)])
    # The least given back that will do: first more of the slow part, then less of
    # all; 20 candidates tried at once (the same sums as _mean_speed's, one at a time).
    for first in (True, False):
        tried = (correction[None] - np.linspace(0.05, 1.0, 20)[:, None, None] * give[None] if first
                 else np.linspace(0.95, 0.0, 20)[:, None, None] * (correction - give)[None])
        path = root_xz[None] + tried
        step = path[:, 1:] - path[:, :-1]
        speeds = np.sqrt(step[..., 0] * step[..., 0] + step[..., 1] * step[..., 1]).mean(axis=1)
        within = np.flatnonzero(np.abs(speeds / target_speed - 1.0) <= allowed)
        if within.size:
            return tried[within[0]]
    return np.zeros_like(correction)


def _root_correction(pos: np.ndarray, speed_in: float, fps: float, loop: bool,
                     speed_scale: float, root_rotation: np.ndarray | None = None
                     ) -> tuple[np.ndarray, int, np.ndarray, np.ndarray | None]:
    """The root path's correction [shape=(n, 2)] (x, z; 0 on the first frame), the
    number of contact intervals, the foot points' ``lows`` (:func:`stance_weights`)
    and, for a loop, the correction of the frame after the last (the next pass's
    first frame: the pass's world translation moves by it; None open),
    from the output's ROOT and foot points ``pos`` [shape=(n, 1 + k, 3)] and the
    input ROOT's mean horizontal step ``speed_in`` (units per frame: the open
    path's speed bound); ``root_rotation``: the ROOT's world rotation, unit
    quaternions (x, y, z, w) [shape=(4, n)] (a loop's heading frame,
    :func:`_loop_correction`)."""
    weights, steps, lows = stance_weights(pos[:, 1:], fps, circular=loop)
    # Per step, minus the weighted mean step of the planted points (weights
    # summing under 1 blend the correction in and out).
    total = weights.sum(axis=0)
    delta = -(weights[:, :, None] * steps).sum(axis=0) / np.maximum(total, 1.0)[:, None]
    pass_shift = None
    if loop:
        whole = _loop_correction(delta, total, root_rotation, fps)
        correction, pass_shift = whole[:-1], whole[-1]
    else:
        correction = np.concatenate([np.zeros((1, 2)), np.cumsum(delta, axis=0)])
        # where no foot is near the ground (a jog's flight): a step there slides nothing
        free = 1.0 - np.minimum(lows.max(axis=0), 1.0)
        target = speed_in * speed_scale
        correction = _bounded(correction, pos[:, 0, [0, 2]], free, fps, target)
    held = (weights >= 0.5).astype(np.int8)  # contact intervals: runs of each point's
    return correction, int(np.count_nonzero(np.diff(held, axis=1, prepend=0) == 1)), lows, pass_shift


def _loop_correction(delta: np.ndarray, total: np.ndarray, root_rotation: np.ndarray | None,
                     fps: float) -> np.ndarray:
    """A loop's root correction [shape=(n + 1, 2)] (x, z; 0 on the first frame, the
    last row the next pass's first frame's) from
    the planted steps' corrections ``delta`` [shape=(n, 2)] (world, on the circle:
    the last step leads to the first frame) and their summed contact weights
    ``total`` [shape=(n,)].

    What the planted steps take is given back where nothing is planted, in the
    ROOT's heading frame (sideways, forward), so the correction's steps sum to
    zero there over the loop: the loop's per-cycle travel in that frame is the
    uncorrected loop's. Given back in world axes, the corrections of a loop that
    turns cancel in the sum: PFNN NewCaptures10 looped to 5.78 s as its cycles
    10–12 turns 357° a pass, and lost 12% of its travel. The heading is ``root_rotation``'s twist about +Y (as
    :mod:`motioncore.pose_signals` reads it) smoothed over :data:`HEADING_SMOOTH_S`
    on the circle: a jog's root sways left and right each step, and a give-back in
    the swaying frame zig-zags (PFNN Flat04 looped to 5 s: path +7%, against +1.4%).
    ``root_motion.per_cycle`` reads the unsmoothed heading: there the corrected
    travel is within 0.3–5% of it (NC10, Flat04 forward).
    The seam's step is corrected like the steps beside it, so a game that applies
    the loop's own steps pass after pass sees no seam. Where the loop turns, the
    pass's world translation moves by the correction's world sum (c(n) ≠ 0: NC10
    looped to 2.82 s, 4.6 units of a 34-unit pass; Flat04 5 s, 9.8 of 91), away
    from the uncorrected loop's (the last row; ``retime`` adds it to the report's
    ``root_velocity_per_s``).
    Without ``root_rotation``: world axes."""
    free = np.maximum(1.0 - np.minimum(total, 1.0), 1e-3)
    if root_rotation is None:
        return _cumulative(delta - free[:, None] * (delta.sum(axis=0) / free.sum())[None])
    h = np.unwrap(2.0 * np.arctan2(root_rotation[1], root_rotation[3]))
    n = h.size
    # each step's heading halfway between its frames (the seam's by the last turn),
    # smoothed on the circle: the loop's turn per pass taken out, then put back
    mid = np.concatenate([0.5 * (h[:-1] + h[1:]), h[-1:] + 0.5 * (h[-1:] - h[-2:-1])])
    ramp = (mid[-1] - mid[0] + (mid[-1] - mid[-2])) * np.arange(n) / n
    size = min(n, max(1, int(round(HEADING_SMOOTH_S * fps))))
    mid = uniform_filter1d(mid - ramp, size, mode="wrap") + ramp
    c, s = np.cos(mid), np.sin(mid)
    # world (x, z) → heading frame (sideways, forward), as pose_signals' root path
    side = c * delta[:, 0] - s * delta[:, 1]
    fwd = s * delta[:, 0] + c * delta[:, 1]
    side -= free * (side.sum() / free.sum())
    fwd -= free * (fwd.sum() / free.sum())
    return _cumulative(np.stack([c * side + s * fwd, -s * side + c * fwd], axis=1))


def _cumulative(delta: np.ndarray) -> np.ndarray:
    """The correction per frame and of the frame after the last [shape=(n + 1, 2)]
    from its circular steps ``delta`` [shape=(n, 2)] (0 first; the last step, back
    to the first frame, is the seam's)."""
    return np.concatenate([np.zeros((1, 2)), np.cumsum(delta, axis=0)])


# -- two-bone leg IK ------------------------------------------------------------

def _axis_angle_quat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit quaternions [shape=(4, n)]: rotations by ``angle`` (radians) about the
    unit ``axis`` [shape=(3, n)]."""
    half = 0.5 * angle
    return np.concatenate([axis * np.sin(half), np.cos(half)[None]], axis=0)


def _norm0(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=0)`` (its very sums), without its dispatch: the IK
    takes a dozen norms of (3, n) arrays a call."""
    return np.sqrt(np.add.reduce(v * v, axis=0))


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norm = _norm0(v)
    ok = norm > 1e-9
    return np.where(ok, v / np.where(ok, norm, 1.0), fallback)


def _two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
              knee_axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (world, quaternions [shape=(4, n)]) that bring the ankle to ``target``:
    ``bend`` about the knee plane's normal (the knee stays in its plane; where the leg
    is straight, ``knee_axis``), then ``swing`` about the hip. Positions [shape=(3, n)]."""
    u, v = hip - knee, ankle - knee
    l1, l2 = _norm0(u), _norm0(v)
    reach = _norm0(target - hip)
    # Near full extension the knee angle changes fast with the reach (it would snap
    # straight): the leg is not stretched beyond STRAIGHT_SHARE of its length, or
    # beyond its own reach where it is already longer.
    now = _norm0(ankle - hip)
    longest = np.maximum(STRAIGHT_SHARE * (l1 + l2), now)
    reach = np.clip(reach, np.abs(l1 - l2) * 1.001 + 1e-9, longest)
    normal = _unit(cross3(u, v), knee_axis)
    cos_now = np.clip((u * v).sum(axis=0) / np.maximum(l1 * l2, 1e-12), -1.0, 1.0)
    cos_new = np.clip((l1 * l1 + l2 * l2 - reach * reach) / np.maximum(2 * l1 * l2, 1e-12),
                      -1.0, 1.0)
    # A nearly straight knee bends fast for a small change of reach (shortening a
    # straight leg by 1% bends it by about 15°): the bend is saturated at
    # MAX_KNEE_DEG, and the swing below aims the leg at the target instead.
    limit = np.radians(MAX_KNEE_DEG)
    bend_angle = limit * np.tanh((np.arccos(cos_new) - np.arccos(cos_now)) / limit)
    bend = _axis_angle_quat(normal, bend_angle)
    bent = knee + rotate_by_quat(bend, v)
    a, b = bent - hip, target - hip
    cross = cross3(a, b)
    angle = np.arctan2(_norm0(cross), (a * b).sum(axis=0))
    swing = _axis_angle_quat(_unit(cross, normal), angle)
    return bend, swing


def _runs_of(active: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    padded = np.zeros(active.size + 2, dtype=np.int8)
    padded[1:-1] = active
    edges = padded[1:] - padded[:-1]
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _foot_shift(positions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per frame, the horizontal shift [shape=(n, 2)] that holds a foot's planted points
    [shape=(n, k, 3)] on their anchors (each contact run's weighted mean position; the
    run at the first or the last frame anchors there, so the ends are kept, and a
    loop's seam), the points' weights [shape=(k, n)] blending it in and out."""
    n = positions.shape[0]
    pull = np.zeros((n, 2))
    total = np.zeros(n)
    for k in range(positions.shape[1]):
        w = weights[k]
        xz = positions[:, k, [0, 2]]
        inside = w > 1e-3
        runs = _runs_of(inside)
        if not runs:
            total += w
            continue
        wide = w[:, None]
        weighted = wide * xz  # (each run's slice of it: the products a run's sum reads)
        anchors = np.zeros((n, 2))
        for a, b in runs:
            if a == 0:
                anchors[a:b] = xz[0]
            elif b == n:
                anchors[a:b] = xz[-1]
            else:
                anchors[a:b] = weighted[a:b].sum(axis=0) / w[a:b].sum()
        # every run's pull at once (the same products, frame by frame), added on its frames only
        pull[inside] += (wide * (anchors - xz))[inside]
        total += w
    return pull / np.maximum(total, 1.0)[:, None]


def _gentle(shift: np.ndarray, limit: float, circular: bool) -> np.ndarray:
    """The foot shift [shape=(n, 2)], low-passed (two passes of a box of 1, 2, 4 …
    frames, the shortest that will do) until its largest second difference is at
    most ``limit`` (units per frame²): the foot and knee it moves then accelerate
    little more than the input's. Open clips keep the first frame (no shift there)."""
    mode = "wrap" if circular else "nearest"
    out = shift
    for size in (1, 2, 4, 8, 16, 32):
        if len(out) < 3:
            break
        d = out[1:] - out[:-1]
        d2 = d[1:] - d[:-1]  # np.diff(out, 2, axis=0), and below np.linalg.norm's sums
        if np.sqrt(np.add.reduce(d2 * d2, axis=1)).max() <= limit:
            break
        out = uniform_filter1d(uniform_filter1d(shift, size + 1, axis=0, mode=mode), size + 1,
                               axis=0, mode=mode)
        if not circular:
            fade = np.clip(1.0 - np.arange(len(out)) / (2.0 * size + 2.0), 0.0, 1.0)
            out = out - fade[:, None] * out[:1]
    return out


def _heading_frame(root: np.ndarray, left: np.ndarray, right: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(ROOT positions [shape=(n, 3)], heading [shape=(n,)], radians) from the hips, as
    :func:`motioncore.kinematics.heading` reads them."""
    across = left - right
    return root, np.unwrap(np.arctan2(-across[:, 2], across[:, 0]))


def _local_xz(point: np.ndarray, frame: tuple[np.ndarray, np.ndarray],
              cos_sin: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """A point's x, z in the heading frame [shape=(n, 2)] (relative to the ROOT, −heading);
    ``cos_sin``: the heading's cosine and sine, when the caller has them."""
    root, yaw = frame
    rel = point - root
    c, s = (np.cos(yaw), np.sin(yaw)) if cos_sin is None else cos_sin
    return np.stack([c * rel[:, 0] - s * rel[:, 2], s * rel[:, 0] + c * rel[:, 2]], axis=1)


def _within_range(shift: np.ndarray, ankle: np.ndarray, frame: tuple[np.ndarray, np.ndarray],
                  bounds: np.ndarray, cos_sin: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> np.ndarray:
    """The shift [shape=(n, 2)] reduced where it would take the ankle's heading-frame
    x or z outside the input's ``bounds`` [shape=(2, 2)]: (min, max) per axis, widened
    to where the ankle already is (the IK adds no overshoot). ``cos_sin``: the
    heading's cosine and sine (both legs read the same)."""
    _, yaw = frame
    c, s = (np.cos(yaw), np.sin(yaw)) if cos_sin is None else cos_sin
    now = _local_xz(ankle, frame, (c, s))
    local = np.stack([c * shift[:, 0] - s * shift[:, 1], s * shift[:, 0] + c * shift[:, 1]], axis=1)
    lo = np.minimum(bounds[:, 0][None], now)
    hi = np.maximum(bounds[:, 1][None], now)
    local = np.clip(now + local, lo, hi) - now
    # back to world axes: the inverse rotation
    return np.stack([c * local[:, 0] + s * local[:, 1], -s * local[:, 0] + c * local[:, 1]], axis=1)


def _legs(motion: Motion, feet: tuple[Foot, ...]) -> list[tuple[Foot, int, int, int]]:
    """(foot, hip, knee, ankle) joints of each foot whose chain the IK can move: the
    ankle (the foot's highest point), its parent (knee) and grandparent (hip), each
    with three rotation channels and a bone of non-zero length."""
    joints = motion.skeleton.joints  # type: ignore[union-attr]
    out = []
    for foot in feet:
        ankle = foot.points[0]
        knee = joints[ankle].parent
        hip = joints[knee].parent if knee is not None else None
        if hip is None or knee is None or joints[hip].parent is None:
            continue  # no knee, or the "hip" is the ROOT (turning it would move the body)
        if any(len(joints[j].rotation_order) != 3 for j in (hip, knee, ankle)):
            continue
        if min(np.linalg.norm(joints[knee].offset), np.linalg.norm(joints[ankle].offset)) < 1e-6:
            continue
        out.append((foot, hip, knee, ankle))
    return out


def _pin_legs(motion: Motion, y: np.ndarray, out: np.ndarray, legs,
              pose: dict[int, tuple[np.ndarray, np.ndarray]], *,
              point_weights: dict[int, np.ndarray], accel_limits: dict[int, float],
              circular: bool, frame: tuple[np.ndarray, np.ndarray] | None = None,
              ranges: dict[int, np.ndarray] | None = None) -> tuple[int, float]:
    """Two-bone IK on each leg where its foot is planted: the foot is shifted
    horizontally onto its anchors (orientation kept, so the toes follow) by
    turning the hip and bending the knee in its plane; ``out``'s rotation
    channels of hip, knee and ankle change on those frames only. Returns the
    number of legs moved and the largest shift (file units). ``pose``: each
    joint's world positions [shape=(n, 3)] and quaternions [shape=(4, n)] in
    ``out`` before the IK; ``frame``: the output's heading frame (ROOT
    position [shape=(n, 3)], heading [shape=(n,)]) and ``ranges`` each ankle's
    heading-frame x, z range in the input [shape=(2, 2)], which a shifted
    ankle does not leave (or not further than it was)."""
    joints = motion.skeleton.joints  # type: ignore[union-attr]
    largest = 0.0
    held = []  # (hip, knee, ankle, frames, the ankle's target [shape=(3, m)])
    cos_sin = None if frame is None else (np.cos(frame[1]), np.sin(frame[1]))
    for foot, hip, knee, ankle in legs:
        pos = {j: pose[j][0] for j in (hip, knee, ankle) + tuple(foot.points)}
        weights = np.stack([point_weights[p] for p in foot.points])
        shift = _foot_shift(np.stack([pos[p] for p in foot.points], axis=1), weights)
        size = np.hypot(shift[:, 0], shift[:, 1])
        # A foot moved by more than a small share of the leg is a pose the input
        # never had: the shift is capped (smoothly, by its size), kept inside the
        # input's range, then made gentle (a cap or a clip alone would kink it).
        thigh, shin = pos[knee] - pos[hip], pos[ankle] - pos[knee]
        leg = _median(np.sqrt(np.add.reduce(thigh * thigh, axis=1))
                      + np.sqrt(np.add.reduce(shin * shin, axis=1)))  # (np.linalg.norm's sums)
        cap = MAX_LEG_SHIFT * leg
        shift *= (cap / np.maximum(size, cap))[:, None]
        if frame is not None:
            shift = _within_range(shift, pos[ankle], frame, ranges[ankle], cos_sin)
        shift = _gentle(shift, accel_limits[ankle], circular)
        size = np.hypot(shift[:, 0], shift[:, 1])
        frames = np.flatnonzero(size > 1e-9)
        if frames.size:
            largest = max(largest, float(size.max()))
            target = pos[ankle][frames].T.copy()
            target[0] += shift[frames, 0]
            target[2] += shift[frames, 1]
            held.append((hip, knee, ankle, frames, target))
    if held:
        _bend_legs(motion, y, out, pose, held)
    return len(held), largest


def _bend_legs(motion: Motion, y: np.ndarray, out: np.ndarray,
               pose: dict[int, tuple[np.ndarray, np.ndarray]], held) -> None:
    """The IK of :func:`_pin_legs` for every held leg at once (their frames side by
    side: the same values as one leg at a time, in a third of the NumPy calls):
    each ``(hip, knee, ankle, frames, target)`` brings that ankle to ``target``
    on ``frames`` and writes the three joints' Euler channels into ``out``, on
    the branch nearest ``y``'s."""
    joints = motion.skeleton.joints  # type: ignore[union-attr]

    def side_by_side(j_of, what: int) -> np.ndarray:  # (components, frames of all legs)
        return np.concatenate([pose[j_of(h)][what][fr].T if what == 0 else pose[j_of(h)][what][:, fr]
                               for h, fr in ((h, h[3]) for h in held)], axis=1)

    hip_p, knee_p, ankle_p = (side_by_side(lambda h, i=i: h[i], 0) for i in range(3))
    q_hip, q_knee, q_ankle = (side_by_side(lambda h, i=i: h[i], 1) for i in range(3))
    q_parent = side_by_side(lambda h: joints[h[0]].parent, 1)
    target = np.concatenate([h[4] for h in held], axis=1)
    knee_axis = rotate_by_quat(q_knee, np.tile([[1.0], [0.0], [0.0]], (1, target.shape[1])))
    bend, swing = _two_bone(hip_p, knee_p, ankle_p, target, knee_axis)
    new_hip = quat_mul(swing, q_hip)
    new_knee = quat_mul(swing, quat_mul(bend, q_knee))
    local = (quat_mul(quat_conj(q_parent), new_hip), quat_mul(quat_conj(new_hip), new_knee),
             quat_mul(quat_conj(new_knee), q_ankle))  # hip, knee, ankle: all legs
    # Each joint's columns in ``local``, then one Euler conversion per rotation order.
    spans, start = [], 0
    for h in held:
        for part in range(3):
            spans.append((h[part], h[3], part, slice(start, start + h[3].size)))
        start += h[3].size
    by_order: dict[str, list] = {}
    for span in spans:
        by_order.setdefault(joints[span[0]].rotation_order, []).append(span)
    for order, group in by_order.items():
        rows = [[motion.channel_index(f"{joints[j].name}.{c}") for c in joints[j].channels
                 if c in ROTATION_CHANNELS] for j, _, _, _ in group]
        q = np.concatenate([local[part][:, cols] for _, _, part, cols in group], axis=1)
        # Each column's three channel rows and its frame: one gather and one
        # scatter for the group (no two columns share a joint and a frame).
        row_of = np.repeat(np.array(rows, dtype=np.intp), [fr.size for _, fr, _, _ in group], axis=0)
        frame_of = np.concatenate([fr for _, fr, _, _ in group])[:, None]
        near = closest_euler_branch(euler_from_quat(order, q).T, None, y[row_of, frame_of])
        out[row_of, frame_of] = near


@dataclass(frozen=True)
class FeetInput:
    """The input side of :func:`plant_feet`, whatever the output's length (a
    retime plan keeps it): the path joint, the feet and legs, and the input's
    foot positions, peak accelerations and heading-frame ankle ranges.
    ``skip`` is why the stage does not run on this motion (None: it runs)."""

    skip: str | None
    target: tuple[str, int, int] = ("", -1, -1)  # the path joint, its X and Z rows
    points: tuple[int, ...] = ()  # foot points, find_feet's order
    legs: tuple[tuple[Foot, int, int, int], ...] = ()  # (foot, hip, knee, ankle)
    chain: tuple[int, ...] = ()  # the joints posed on the output: root, points, leg chains
    chain_names: tuple[str, ...] = ()  # ... their names (whose rotations a retime's undo can hand over)
    root_speed_in: float = 0.0  # the input ROOT's mean horizontal step (units per frame)
    peaks: np.ndarray | None = None  # each point's peak acceleration in the input
    ranges: tuple[tuple[int, np.ndarray], ...] = ()  # ankle → heading-frame x/z range (2, 2)
    planted_share: float = 0.0  # the input's feet near the ground: _planted_share


def _with_ancestors(joints, ks: list[int]) -> set[int]:
    """The joints ``ks`` and every joint above them."""
    out: set[int] = set()
    for k in ks:
        while k is not None and k not in out:
            out.add(k)
            k = joints[k].parent
    return out


def analyse_feet(motion: Motion) -> FeetInput:
    """:class:`FeetInput` of ``motion`` (a Motion with a skeleton)."""
    target = _path_joint(motion)
    if target is None:
        return FeetInput("the skeleton's ROOT has no X and Z position channels")
    if motion.n_frames < 8:
        return FeetInput("too few frames")
    root = motion.skeleton.roots[0]  # type: ignore[union-attr]
    joints = motion.skeleton.joints  # type: ignore[union-attr]
    named = [i for i, j in enumerate(joints)
             if any(w in j.name.rsplit(":", 1)[-1].lower() for w in _FOOT_WORDS)]
    # The named feet's chains, every frame, in one pass: the feet are found on a
    # subsample of it, and the ROOT, foot points and hips read from it.
    posed = sorted(_with_ancestors(joints, named + [root])) if named else []
    posed_in = chain_positions(motion, posed) if posed else None
    feet = _feet(motion, named, None if posed_in is None else posed_in[:, [posed.index(j) for j in named]])
    points = [pt for foot in feet for pt in foot.points]
    if not points:
        return FeetInput("no feet found")
    legs = _legs(motion, feet)
    hips = [legs[0][1], legs[1][1]] if len(legs) == 2 else []  # (left, right): find_feet's order
    wanted = [root] + points + hips
    all_in = (posed_in[:, [posed.index(j) for j in wanted]] if set(wanted) <= set(posed)
              else chain_positions(motion, wanted))
    pos_in = all_in[:, : 1 + len(points)]
    share = _planted_share(pos_in[:, 1:])
    if not np.isfinite(share):
        return FeetInput("the input's feet are not planted (no foot stays near the ground "
                         "for 6 frames); left as they are")
    if not share < PLANTED_SHARE:
        return FeetInput(f"the input's feet are not planted (near the ground they move at "
                         f"{share:.2f} of their fast speed: an in-place clip); left as they are")
    chain = list(dict.fromkeys([root] + points + [j for _, hip, knee, ankle in legs
                                                  for j in (joints[hip].parent, hip, knee, ankle)]))
    ranges = []
    if hips:
        frame_in = _heading_frame(all_in[:, 0], all_in[:, -2], all_in[:, -1])
        for _, _, _, ankle in legs:
            local = _local_xz(pos_in[:, 1 + points.index(ankle)], frame_in)
            ranges.append((ankle, np.stack([local.min(axis=0), local.max(axis=0)], axis=1)))
    return FeetInput(None, target=target, points=tuple(points), legs=tuple(legs),
                     chain=tuple(chain), chain_names=tuple(joints[j].name for j in chain),
                     root_speed_in=_mean_speed(pos_in[:, 0, [0, 2]]),
                     peaks=_peak_accelerations(pos_in),
                     ranges=tuple(ranges), planted_share=share)


def plant_feet(motion: Motion, data: np.ndarray, *, loop: bool = False,
               speed_scale: float = 1.0, ik: bool = True,
               out: np.ndarray | None = None, feet_input: "FeetInput | None" = None,
               rotations: Mapping[str, np.ndarray] | None = None
               ) -> tuple[np.ndarray, FootPlanting]:
    """Keep each planted foot of ``data`` (a retime of ``motion``) where it landed.

    Parameters
    ----------
    motion : Motion with a skeleton: the retime's input (its feet must be planted)
    data : array_like [shape=(n_channels, n_frames_out)], the retimed channels
    loop : bool, ``data`` is a loop (its last frame leads to its first)
    speed_scale : float, the root's speed per frame in ``data`` over the input's as
        the retime meant it (1 where the cadence is kept; ``n / n_out`` where the
        motion plays slower): the bound on the speed change is taken from it
    ik : bool, then pin each stance foot with two-bone leg IK (hip, knee, ankle)
        where the root's correction leaves it sliding; not run where the feet
        then slide no more than the input's own (``FootPlanting.ik_skipped`` says so)
    out : optional array to write into (may be ``data`` itself, in place)
    feet_input : :func:`analyse_feet` of ``motion`` (its length-independent
        part, kept in a retime plan); computed here when None
    rotations : optional local rotations of some joints in ``data``, unit
        quaternions [shape=(4, n_frames_out)] by joint name (what a retime's
        undo made: :func:`motioncore.pose_signals.from_pose_signals_and_rotations`),
        so the output is posed without converting those angles again
        (:func:`motioncore.kinematics.chain_pose`; the same poses to rounding)

    Returns
    -------
    (channels [shape=(n_channels, n_frames_out)], FootPlanting)

    The ROOT's X and Z position channels change by the correction ``c(t)``,
    ``c(0) = 0`` (the first frame is kept), and, with ``ik``, the rotation
    channels of each leg's hip, knee and ankle on its stance frames; where the
    stage does not run, the channels come back as they are (``out`` filled
    when given).
    """
    y = np.asarray(data, dtype=np.float64)
    if out is None:
        out = np.array(y, dtype=np.float64, copy=True)
    elif out is not y:
        out[...] = y
    fin = analyse_feet(motion) if feet_input is None else feet_input
    if fin.skip is not None:
        return out, FootPlanting(False, fin.skip)
    if y.shape[1] < 8:
        return out, FootPlanting(False, "too few frames")
    joint, row_x, row_z = fin.target
    points, root = list(fin.points), fin.chain[0]
    legs = list(fin.legs) if ik else []
    hips = [legs[0][1], legs[1][1]] if len(legs) == 2 else []  # (left, right): find_feet's order
    chain = list(fin.chain) if ik else list(dict.fromkeys([root] + points))
    pos_all, rot_all = chain_pose(motion, chain, y, rotations=rotations)
    pos = pos_all[:, : 1 + len(points)]
    correction, intervals, lows, pass_shift = _root_correction(pos, fin.root_speed_in, motion.fps, loop,
                                                   speed_scale, root_rotation=rot_all[:, 0])
    root_xz = pos[:, 0, [0, 2]]
    base = _mean_speed(root_xz)
    speed_change = _mean_speed(root_xz + correction) / base - 1.0 if base > 0 else 0.0
    out[row_x] = y[row_x] + correction[:, 0]
    out[row_z] = y[row_z] + correction[:, 1]
    legs_moved, largest_shift, ik_skipped = 0, 0.0, ""
    if legs:
        # What the root could not take (its speed bound, two feet that disagree):
        # each stance leg holds its foot, weights from the corrected path.
        pos_after = pos_all.copy()
        pos_after[:, :, 0] += correction[:, :1]
        pos_after[:, :, 2] += correction[:, 1:]
        pose = {j: (pos_after[:, i], rot_all[:, i]) for i, j in enumerate(chain)}
        moved = np.stack([pose[pt][0] for pt in points], axis=1)
        share = _planted_share(moved)
        if share <= fin.planted_share:
            # The root's correction already plants the feet as the input's are: the
            # IK would only bend the legs off the input's poses (cmu_08_01 cgspeed
            # x0.5 harmonic loop: novelty 0.20 -> 0.72 for a slide of 0.74 -> 0.58).
            ik_skipped = (f"after the root's correction the output's feet near the ground move at "
                          f"{share:.3f} of their fast speed, no more than the input's {fin.planted_share:.3f}")
            legs = []
    if legs:
        # (the correction is horizontal: the points' heights, and so their lows, are the same)
        w_after, _, _ = stance_weights(moved, motion.fps, circular=loop, slow_share=IK_SLOW_SHARE,
                                       lows=lows)
        w_frames = _frame_weights(w_after, loop, motion.fps)
        peaks = fin.peaks * speed_scale ** 2
        frame, ranges = None, None
        if hips:
            ranges = dict(fin.ranges)
            frame = _heading_frame(pose[root][0], pose[hips[0]][0], pose[hips[1]][0])
        legs_moved, largest_shift = _pin_legs(
            motion, y, out, legs, pose,
            point_weights={pt: w_frames[i] for i, pt in enumerate(points)},
            accel_limits={pt: IK_ACCEL_SHARE * peaks[i] for i, pt in enumerate(points)},
            circular=loop, frame=frame, ranges=ranges)
    return out, FootPlanting(True, "root path corrected", joint=joint,
                             contact_intervals=intervals,
                             max_correction=float(np.hypot(*correction.T).max()),
                             speed_change=float(speed_change), legs_pinned=legs_moved,
                             max_leg_shift=largest_shift, loop=loop,
                             pass_shift=None if pass_shift is None else (float(pass_shift[0]),
                                                                         float(pass_shift[1])),
                             ik_skipped=ik_skipped)
