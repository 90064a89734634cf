"""Planted feet: correct a retimed clip's root path so a foot in contact stays put.

A retime mixes cycles (LCT blocks, harmonic texture); where the mixed cycles
do not put their feet down at the same phase, or a blend's legs sweep back a
little slower or faster than the root moves, the stance foot slides. The
least invasive fix leaves every pose as it is and moves only the root's
horizontal path (the root's X and Z position channels): while a foot point
is planted, the root's step is corrected by minus that point's step, so the
point does not move. Poses relative to the root (novelty, jumps, overshoot),
the heading and the turning rate are untouched; only the path changes.

- **Contacts** come from the output's own forward kinematics, by the rule the
  pose-space yardstick uses for "near its lowest" (within 15% of the point's
  height range above its 5th percentile) plus a speed gate (below a quarter
  of its 95th-percentile speed, a soft ramp up to a half). The output is
  what must be planted: the input's contacts carried through a time map
  would need a map for every path (the harmonic path synthesises, it has
  none), and on a blend of two cycles the two sources' contacts disagree.
- **Weights**: each foot point's contact is soft (ramps in height and
  speed, then smoothed over :data:`SMOOTH_S`), so the correction blends in
  and out over a few frames at a touch-down or a lift-off; in double support
  the correction is the weighted mean of what each planted point asks.
- **Loop mode**: the steps are taken on the circle (the last frame leads to
  the first), and the correction's net travel over the loop is removed
  where no foot is planted (spread over the frames by their weight), so the
  correction itself loops and the loop's per-cycle travel is kept.
- **Bounds** (open clips): the root's mean speed must stay within
  :data:`MAX_SPEED_CHANGE` of the input's (times the retime's own speed
  scale), or no further from it than before, so it keeps its bar. Beyond
  that, the correction's slow part (its drift over a second: a blend whose
  legs sweep back slower than the root travels) is given back, where the
  feet are least planted (a jog's flight), keeping the part that stops a
  foot sliding to and fro.
- **Not run** where the input's own feet are not planted (an in-place walk
  whose feet slide back under a still root: planting them would make it
  travel): the input's median stance speed must be under
  :data:`PLANTED_SHARE` of its feet's 95th-percentile speed.

:func:`plant_feet` returns the corrected channels and a :class:`FootPlanting`
saying what ran.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from .kinematics import chain_positions, find_feet, forward_kinematics
from .motion import Motion

__all__ = ["FootPlanting", "plant_feet", "stance_weights"]

# A point is near its lowest within this share of its height range (the yardstick's 15%),
# and not at all beyond the second figure (the soft ramp in between).
LOW_SHARE = (0.15, 0.25)
# ... and slow below this share of its 95th-percentile speed, not at all beyond the second.
SLOW_SHARE = (0.25, 0.5)
# Contact weights are smoothed over this many seconds (a blend in and out).
SMOOTH_S = 0.05
# The input's feet are planted when their median speed near the ground is under this
# share of their 95th-percentile speed (the corpus walks and runs: 0.005–0.12; the Mixamo
# in-place walk, whose feet slide back under a still root: 0.50).
PLANTED_SHARE = 0.2
# Open clips: the correction may change the root's mean speed by at most this share.
MAX_SPEED_CHANGE = 0.02
# What the speed bound gives back goes to steps by their freedom (1 − the largest
# contact weight) plus this floor (a walk is never quite free).
FREE_FLOOR = 0.02


@dataclass(frozen=True)
class FootPlanting:
    """What :func:`plant_feet` did.

    ``ran``: the root path was corrected; ``reason``: why not, or what ran;
    ``joint``: the joint whose X/Z position channels were corrected;
    ``contact_intervals``: planted runs found over all foot points;
    ``max_correction``: the largest horizontal offset applied (file units);
    ``speed_change``: the relative change of the root's mean speed.
    """

    ran: bool
    reason: str
    joint: str | None = None
    contact_intervals: int = 0
    max_correction: float = 0.0
    speed_change: float = 0.0

    def note(self, unit: str = "units") -> str:
        """One line for a report: the path taken, in words."""
        if not self.ran:
            return f"feet not planted: {self.reason}"
        return (f"feet planted: root path ({self.joint} X/Z) corrected on "
                f"{self.contact_intervals} contact intervals, max correction "
                f"{self.max_correction:.3g} {unit}, root speed changed by "
                f"{100 * self.speed_change:+.2f}%")


def _ramp(value: np.ndarray, full: float, none: float) -> np.ndarray:
    """1 at or below ``full``, 0 at or above ``none``, linear between."""
    return np.clip((none - value) / max(none - full, 1e-12), 0.0, 1.0)


def _steps(p: np.ndarray, circular: bool) -> np.ndarray:
    """Horizontal steps (x, z) of a point [shape=(n, 3)] → [shape=(n − 1 or n, 2)]."""
    xz = p[:, [0, 2]]
    d = np.diff(xz, axis=0)
    if circular:
        # The step from the last frame to the first is unknown in world axes (the
        # loop travels); the mean of its neighbours stands in for it.
        d = np.concatenate([d, 0.5 * (d[-1:] + d[:1])], axis=0)
    return d


def stance_weights(positions: np.ndarray, fps: float, *, circular: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Soft contact weights per step and the steps of each foot point.

    ``positions`` [shape=(n_frames, n_points, 3)] (world, +Y up). Returns
    ``weights`` [shape=(n_points, n_steps)] in [0, 1] and ``steps``
    [shape=(n_points, n_steps, 2)] (x, z per frame); ``n_steps`` is
    ``n_frames − 1`` (open) or ``n_frames`` (circular: the last step leads to
    the first frame).
    """
    smooth = max(1, int(round(SMOOTH_S * fps)))
    weights, steps = [], []
    for k in range(positions.shape[1]):
        p = positions[:, k]
        h = p[:, 1]
        lo, hi = np.percentile(h, [5, 95])
        span = max(hi - lo, 1e-12)
        d = _steps(p, circular)
        speed = np.hypot(d[:, 0], d[:, 1])
        v95 = max(float(np.percentile(speed, 95)), 1e-12)
        low = _ramp(h - lo, LOW_SHARE[0] * span, LOW_SHARE[1] * span)
        low_step = np.minimum(low, np.roll(low, -1)) if circular else np.minimum(low[:-1], low[1:])
        w = low_step * _ramp(speed, SLOW_SHARE[0] * v95, SLOW_SHARE[1] * v95)
        weights.append(uniform_filter1d(w, smooth, mode="wrap" if circular else "nearest"))
        steps.append(d)
    n_steps = positions.shape[0] - (0 if circular else 1)
    if not weights:
        return np.zeros((0, n_steps)), np.zeros((0, n_steps, 2))
    return np.stack(weights), np.stack(steps)


def _planted_share(positions: np.ndarray) -> float:
    """The median speed near the ground over the 95th-percentile speed, median over
    foot points [shape=(n_frames, n_points, 3)]: about 0.01–0.03 for planted feet."""
    shares = []
    for k in range(positions.shape[1]):
        p = positions[:, k]
        h = p[:, 1]
        lo, hi = np.percentile(h, [5, 95])
        low = h < lo + LOW_SHARE[0] * (hi - lo)
        both = low[1:] & low[:-1]
        speed = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=1)
        if both.sum() > 5:
            shares.append(float(np.median(speed[both]) / max(np.percentile(speed, 95), 1e-12)))
    return float(np.median(shares)) if shares else float("inf")


def _foot_points(motion: Motion) -> list[int]:
    """The feet's joints (:func:`motioncore.kinematics.find_feet`), found on a
    subsample of the input's frames (names decide; heights only without them)."""
    stride = max(1, motion.n_frames // 256)
    kin = forward_kinematics(motion, motion.data[:, ::stride], end_sites=False)
    return [pt for foot in find_feet(kin) for pt in foot.points]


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


def _runs(active: np.ndarray) -> int:
    """Number of runs of True in a bool array."""
    if not active.size:
        return 0
    return int(np.count_nonzero(np.diff(np.concatenate([[0], active.astype(np.int8)])) == 1))


def _mean_speed(xz: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xz, axis=0), axis=1).mean())


def _bounded(correction: np.ndarray, root_xz: np.ndarray, free: np.ndarray, fps: float,
             target_speed: float) -> np.ndarray:
    """The correction, with as much of its slow part (its drift over one second)
    given back as needed for the root's mean speed to stay within
    :data:`MAX_SPEED_CHANGE` of ``target_speed`` (units per frame; or no further
    from it than before the correction). What is given back goes where the
    feet are least planted (``free`` per step, 0 to 1: a jog's flight, a foot
    rolling off), within each second, so the planted frames keep their
    correction."""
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
    slow_step = np.diff(slow, axis=0)
    share = free + FREE_FLOOR
    share = share / uniform_filter1d(share, window, mode="nearest")
    give = np.concatenate([np.zeros((1, 2)), np.cumsum(slow_step * share[:, None], axis=0)])
    for a in np.linspace(0.05, 1.0, 20):
        c = correction - a * give
        if change(c) <= allowed:
            return c
    for b in np.linspace(0.95, 0.0, 20):
        c = b * (correction - give)
        if change(c) <= allowed:
            return c
    return np.zeros_like(correction)


def plant_feet(motion: Motion, data: np.ndarray, *, loop: bool = False,
               speed_scale: float = 1.0, out: np.ndarray | None = None) -> tuple[np.ndarray, FootPlanting]:
    """Keep each planted foot of ``data`` (a retime of ``motion``) where it landed.

    Parameters
    ----------
    motion : Motion with a skeleton: the retime's input (its feet must be planted)
    data : array_like [shape=(n_channels, n_frames_out)], the retimed channels
    loop : bool, ``data`` is a loop (its last frame leads to its first)
    speed_scale : float, the root's speed per frame in ``data`` over the input's as
        the retime meant it (1 where the cadence is kept; ``n / n_out`` where the
        motion plays slower): the bound on the speed change is taken from it
    out : optional array to write into (may be ``data`` itself, in place)

    Returns
    -------
    (channels [shape=(n_channels, n_frames_out)], FootPlanting)

    Only the ROOT's X and Z position channels change, by the correction
    ``c(t)`` with ``c(0) = 0`` (the first frame is kept); where the stage does
    not run, the channels come back as they are (``out`` filled when given).
    """
    y = np.asarray(data, dtype=np.float64)
    if out is None:
        out = np.array(y, dtype=np.float64, copy=True)
    elif out is not y:
        out[...] = y
    target = _path_joint(motion)
    if target is None:
        return out, FootPlanting(False, "the skeleton's ROOT has no X and Z position channels")
    joint, row_x, row_z = target
    n = y.shape[1]
    if n < 8 or motion.n_frames < 8:
        return out, FootPlanting(False, "too few frames")
    points = _foot_points(motion)
    if not points:
        return out, FootPlanting(False, "no feet found")
    root = motion.skeleton.roots[0]  # type: ignore[union-attr]
    pos_in = chain_positions(motion, [root] + points)
    share = _planted_share(pos_in[:, 1:])
    if not share < PLANTED_SHARE:
        return out, FootPlanting(
            False, f"the input's feet are not planted (near the ground they move at {share:.2f} "
                   "of their fast speed: an in-place clip); left as they are")
    pos = chain_positions(motion, [root] + points, y)
    weights, steps = stance_weights(pos[:, 1:], motion.fps, circular=loop)
    # Per step, minus the weighted mean step of the planted points (weights
    # summing under 1 blend the correction in and out).
    total = weights.sum(axis=0)
    delta = -(weights[:, :, None] * steps).sum(axis=0) / np.maximum(total, 1.0)[:, None]
    root_xz = pos[:, 0, [0, 2]]
    if loop:
        # The net change goes back where nothing is planted, so c loops (c(n) = c(0))
        # and the loop's travel per cycle is kept.
        free = np.maximum(1.0 - np.minimum(total, 1.0), 1e-3)
        delta -= free[:, None] * (delta.sum(axis=0) / free.sum())[None]
        correction = np.concatenate([np.zeros((1, 2)), np.cumsum(delta[:-1], axis=0)])
    else:
        correction = np.concatenate([np.zeros((1, 2)), np.cumsum(delta, axis=0)])
        free = 1.0 - np.minimum(weights.max(axis=0), 1.0)
        target = _mean_speed(pos_in[:, 0, [0, 2]]) * speed_scale
        correction = _bounded(correction, root_xz, free, motion.fps, target)
    base = _mean_speed(root_xz)
    speed_change = _mean_speed(root_xz + correction) / base - 1.0 if base > 0 else 0.0
    out[row_x] = y[row_x] + correction[:, 0]
    out[row_z] = y[row_z] + correction[:, 1]
    intervals = sum(_runs(w >= 0.5) for w in weights)
    return out, FootPlanting(True, "root path corrected", joint=joint,
                             contact_intervals=intervals,
                             max_correction=float(np.hypot(*correction.T).max()),
                             speed_change=float(speed_change))
