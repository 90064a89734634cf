"""Forward kinematics of a BVH motion: joint positions, heading, feet and their contacts.

Conventions (BVH's): +Y is up; a joint's rotation channels are Euler angles in
degrees, composed intrinsically in the order the channels are listed
(``Zrotation Xrotation Yrotation`` is ``R = Rz·Rx·Ry``); a joint's position
channels, where it has them, replace the matching components of its OFFSET
(for the ROOT they are its position in the world). Positions are in the file's
length unit, arrays are ``(n_frames, n_points, 3)`` with time first (one pose
per row, as a game reads them), and the points are the joints in file order
followed, when asked for, by the End Sites.

The heading is the yaw of the body's forward direction, taken from the hips'
left-right axis (forward = left-to-right-hip axis × up); "in the root's
heading frame" means relative to the ROOT joint and rotated by −heading about
+Y, so the walker faces +Z and its left is +X whatever its path.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.ndimage import percentile_filter, uniform_filter1d
from scipy.spatial.transform import Rotation

from .errors import MotionValidationError, ParameterError
from .motion import Motion, POSITION_CHANNELS, ROTATION_CHANNELS, Skeleton
from .pose_signals import quat_from_euler, quat_mul

__all__ = [
    "Kinematics",
    "Foot",
    "forward_kinematics",
    "heading",
    "heading_frame_positions",
    "hip_joints",
    "find_feet",
    "foot_contacts",
    "touch_downs",
    "stride_labels",
    "foot_speed",
    "swing_instants",
    "chain_positions",
    "chain_pose",
    "cross3",
    "rotate_by_quat",
]


@dataclass(frozen=True, eq=False)
class Kinematics:
    """World positions of a skeleton's points over a clip.

    Attributes
    ----------
    names : tuple of str, one per point: joint names, then ``"<joint>/End"``
        for End Sites (when included)
    parents : tuple of int, each point's parent point (−1 for a ROOT)
    is_end_site : np.ndarray [shape=(n_points,)], bool
    positions : np.ndarray [shape=(n_frames, n_points, 3)], world positions
        (file units), read-only
    fps : float
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    is_end_site: np.ndarray
    positions: np.ndarray
    fps: float

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ParameterError(f"no joint named {name!r}", parameter="joint") from None


def _posable(motion: Motion, data: object | None) -> tuple[Skeleton, np.ndarray]:
    """The motion's skeleton and the channels to pose [shape=(n_channels, n_frames)]
    (``data``, or the motion's own), refused with a field name when they cannot be posed."""
    skeleton = motion.skeleton
    if skeleton is None:
        raise MotionValidationError("forward kinematics needs a skeleton (a BVH hierarchy)",
                                    field="skeleton")
    x = motion.data if data is None else np.asarray(data, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] != motion.n_channels:
        raise MotionValidationError(
            f"data must have shape ({motion.n_channels}, n_frames), got {x.shape}", field="data")
    return skeleton, x


def forward_kinematics(motion: Motion, data: object | None = None, *,
                       end_sites: bool = True) -> Kinematics:
    """Pose every frame of ``motion`` (or of ``data``, the same channels) by forward kinematics.

    Parameters
    ----------
    motion : Motion with a skeleton (a BVH hierarchy)
    data : array_like [shape=(n_channels, n_frames)], optional; another clip of
        the same channels (a retimed output), posed with ``motion``'s skeleton
    end_sites : bool, also return the End Sites' positions

    Returns
    -------
    Kinematics, positions [shape=(n_frames, n_points, 3)]

    Vectorised over frames: one ``Rotation`` of ``n_frames`` rotations per
    joint, composed with its parent's (joints are in depth-first file order,
    so a parent is always posed before its children).
    """
    skeleton, x = _posable(motion, data)
    n = x.shape[1]
    joints = skeleton.joints
    row = {name: i for i, name in enumerate(motion.channels)}
    world_pos = np.zeros((n, len(joints), 3))
    world_rot: list[Rotation] = []
    for k, joint in enumerate(joints):
        local = np.tile(np.asarray(joint.offset, dtype=np.float64), (n, 1))
        for c in joint.position_channels:
            local[:, POSITION_CHANNELS.index(c)] = x[row[f"{joint.name}.{c}"]]
        order = joint.rotation_order
        if order:
            angles = np.stack([x[row[f"{joint.name}.{c}"]] for c in joint.channels
                               if c in ROTATION_CHANNELS], axis=1)
            local_rot = Rotation.from_euler(order, angles, degrees=True)
        else:
            local_rot = Rotation.identity(n)
        if joint.parent is None:
            world_pos[:, k] = local
            world_rot.append(local_rot)
        else:
            parent_rot = world_rot[joint.parent]
            world_pos[:, k] = world_pos[:, joint.parent] + parent_rot.apply(local)
            world_rot.append(parent_rot * local_rot)
    names = [j.name for j in joints]
    parents = [-1 if j.parent is None else j.parent for j in joints]
    positions = world_pos
    if end_sites:
        ends = [(k, j) for k, j in enumerate(joints) if j.end_site is not None]
        if ends:
            tips = np.stack([world_pos[:, k] + world_rot[k].apply(np.asarray(j.end_site, float))
                             for k, j in ends], axis=1)
            positions = np.concatenate([world_pos, tips], axis=1)
            names += [f"{j.name}/End" for _, j in ends]
            parents += [k for k, _ in ends]
    is_end = np.zeros(len(names), dtype=bool)
    is_end[len(joints):] = True
    positions.setflags(write=False)
    is_end.setflags(write=False)
    return Kinematics(tuple(names), tuple(parents), is_end, positions, motion.fps)


# -- names ---------------------------------------------------------------------

def _bare(name: str) -> str:
    """A joint name without a ``prefix:`` (``mixamorig7:LeftUpLeg``), lower case."""
    return name.rsplit(":", 1)[-1].lower()


def _side(name: str) -> str | None:
    """``"left"``, ``"right"`` or None, from the usual spellings: ``LeftFoot``,
    ``lFoot``, ``LHipJoint``, ``Foot_L``, ``l_ankle``."""
    bare = name.rsplit(":", 1)[-1]
    low = bare.lower()
    if low.startswith("left") or re.search(r"(^|[_.\s])l([_.\s]|$)", low) or low.endswith("_l") \
            or re.match(r"^l[A-Z]", bare):
        return "left"
    if low.startswith("right") or re.search(r"(^|[_.\s])r([_.\s]|$)", low) or low.endswith("_r") \
            or re.match(r"^r[A-Z]", bare):
        return "right"
    return None


# Upper-leg spellings, most specific first (CMU LeftUpLeg, Daz lThigh, Bandai
# UpperLeg_L, …); the first that names a left and a right joint standing
# apart wins.
_HIP_WORDS = ("upleg", "thigh", "upperleg", "hip", "leg")


def hip_joints(kin: Kinematics) -> tuple[int, int] | None:
    """(left, right) upper-leg joints: the first spelling in ``_HIP_WORDS`` that
    names both sides and whose two joints stand apart in the ground plane; None."""
    names = [_bare(n) for n in kin.names]
    for word in _HIP_WORDS:
        sides: dict[str, int] = {}
        for i, n in enumerate(names):
            if kin.is_end_site[i] or word not in n or (word == "leg" and ("lower" in n or "up" in n)):
                continue
            side = _side(kin.names[i])
            if side is not None and side not in sides:
                sides[side] = i
        if len(sides) == 2:
            left, right = sides["left"], sides["right"]
            d = kin.positions[:, left] - kin.positions[:, right]
            if np.median(np.hypot(d[:, 0], d[:, 2])) > 1e-3:
                return left, right
    return None


def heading(kin: Kinematics) -> np.ndarray:
    """The yaw of the body's forward direction per frame, radians, unwrapped (n_frames,).

    Forward is the hips' left-right axis × up (+Y): 0 faces +Z, π/2 faces +X.
    Without a left and right hip (a crab), 0 throughout: positions are then
    read relative to the ROOT in the world's axes.
    """
    pair = hip_joints(kin)
    if pair is None:
        return np.zeros(kin.n_frames)
    across = kin.positions[:, pair[0]] - kin.positions[:, pair[1]]
    return np.unwrap(np.arctan2(-across[:, 2], across[:, 0]))


def heading_frame_positions(kin: Kinematics, yaw: np.ndarray | None = None) -> np.ndarray:
    """Point positions relative to the ROOT joint, rotated by −heading about +Y
    (the walker faces +Z, its left is +X): [shape=(n_frames, n_points, 3)]."""
    yaw = heading(kin) if yaw is None else np.asarray(yaw, dtype=np.float64)
    rel = kin.positions - kin.positions[:, :1]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    out = rel.copy()
    # R_y(−ψ): x' = cos ψ·x − sin ψ·z, z' = sin ψ·x + cos ψ·z
    out[..., 0] = c * rel[..., 0] - s * rel[..., 2]
    out[..., 2] = s * rel[..., 0] + c * rel[..., 2]
    return out


# -- feet ----------------------------------------------------------------------

@dataclass(frozen=True)
class Foot:
    """One foot: its side and the points that touch the ground (ankle, toes), lowest last."""

    side: str | None
    points: tuple[int, ...]
    found_by: str  # "name" or "height"


_FOOT_WORDS = ("foot", "toe", "ankle", "heel")


def find_feet(kin: Kinematics) -> tuple[Foot, ...]:
    """The feet: joints named foot/toe/ankle/heel (not End Sites), grouped by
    side; when no joint is so named (a crab, a rig named bone_01…), the
    non-End-Site points whose median height lies in the lowest 10% of the
    skeleton's height range, each its own foot.
    """
    by_side: dict[str | None, list[int]] = {}
    for i, name in enumerate(kin.names):
        bare = _bare(name)
        if kin.is_end_site[i] or "end" in bare or not any(w in bare for w in _FOOT_WORDS):
            continue
        by_side.setdefault(_side(name), []).append(i)
    if by_side:
        height = np.median(kin.positions[:, :, 1], axis=0)
        return tuple(Foot(side, tuple(sorted(points, key=lambda i: -height[i])), "name")
                     for side, points in sorted(by_side.items(), key=lambda kv: str(kv[0])))
    height = np.median(kin.positions[:, :, 1], axis=0)
    joints = np.flatnonzero(~kin.is_end_site)
    lo, hi = height[joints].min(), height[joints].max()
    if not hi > lo:
        return ()
    low = [int(i) for i in joints if height[i] <= lo + 0.1 * (hi - lo) and i != 0]
    return tuple(Foot(None, (i,), "height") for i in low)


def foot_contacts(kin: Kinematics, point: int, *, height_share: float = 0.15,
                  speed_share: float = 0.25) -> np.ndarray:
    """Frames at which ``point`` is planted: bool [shape=(n_frames,)].

    Planted: within ``height_share`` of its height range (5th to 95th
    percentile) above its 5th percentile, and slow: a horizontal speed below
    ``speed_share`` of its 95th-percentile speed (a foot swinging at its
    lowest, or an in-place walk's foot sliding back, is low but not slow
    enough on a walk that travels; on an in-place walk the threshold is
    relative, so the stance foot still counts).
    """
    p = kin.positions[:, point]
    h = p[:, 1]
    lo, hi = np.percentile(h, 5), np.percentile(h, 95)
    low = h <= lo + height_share * (hi - lo)
    v = np.zeros(len(p))
    if len(p) > 1:
        step = np.hypot(*np.diff(p[:, [0, 2]], axis=0).T) * kin.fps
        v[1:-1] = 0.5 * (step[1:] + step[:-1])
        v[0], v[-1] = step[0], step[-1]
    slow = v <= speed_share * max(np.percentile(v, 95), 1e-12)
    return low & slow


def touch_downs(contact: np.ndarray, fps: float, *, min_gap_s: float = 0.08,
                min_contact_s: float = 0.04) -> np.ndarray:
    """Frames where a planted run begins (touch-downs), int [shape=(n_touch,)].

    Runs separated by less than ``min_gap_s`` are one contact (a heel-toe
    roll), runs shorter than ``min_contact_s`` are noise. The first frame is
    not a touch-down (the foot may have been planted before the clip began).
    """
    c = np.asarray(contact, dtype=bool)
    if c.size == 0:
        return np.zeros(0, dtype=np.intp)
    edges = np.diff(np.concatenate([[0], c.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    runs: list[list[int]] = []
    gap, least = max(1, int(round(min_gap_s * fps))), max(1, int(round(min_contact_s * fps)))
    for a, b in zip(starts, stops):
        if runs and a - runs[-1][1] < gap:
            runs[-1][1] = int(b)
        else:
            runs.append([int(a), int(b)])
    return np.array([a for a, b in runs if b - a >= least and a > 0], dtype=np.intp)


def foot_speed(kin: Kinematics, foot: Foot, *, smooth_s: float = 0.04) -> np.ndarray:
    """Horizontal speed of a foot (the mean over its points), file units per second,
    smoothed over ``smooth_s``: [shape=(n_frames,)]."""
    p = kin.positions[:, list(foot.points)][:, :, [0, 2]]
    if len(p) < 2:
        return np.zeros(len(p))
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=1) * kin.fps
    v = np.concatenate([step[:1], 0.5 * (step[1:] + step[:-1]), step[-1:]])
    return uniform_filter1d(v, max(1, int(round(smooth_s * kin.fps))), mode="nearest")


def swing_instants(kin: Kinematics, foot: Foot, *, window_s: float = 2.0,
                   share: float = 0.5, min_speed_legs: float = 0.8) -> np.ndarray:
    """The middle of each swing of ``foot``, fractional frames [shape=(n_swings,)].

    A swing: the foot moves faster than ``share`` of its local 90th-percentile
    speed (over ``window_s``: a jog's swing is faster than a walk's), while
    that local reference exceeds ``min_speed_legs`` leg lengths per second (a
    walker who stands and shuffles does not swing). Its instant is the
    speed-weighted mean frame of the run: steadier than the touch-down frame,
    which a heel-toe roll or a toe-strike shifts by a few frames.
    """
    v = foot_speed(kin, foot)
    n = len(v)
    if n < 4:
        return np.zeros(0)
    size = max(3, int(window_s * kin.fps) | 1)
    reference = percentile_filter(v, 90, size=size, mode="nearest")
    leg = float(np.median(kin.positions[:, 0, 1] - kin.positions[:, foot.points[-1], 1]))
    fast = (v > share * reference) & (reference > min_speed_legs * max(leg, 1e-9))
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    least = max(2, int(round(0.05 * kin.fps)))
    out = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        if b - a >= least and a > 0 and b < n:  # a swing cut by the clip's ends has no middle
            w = v[a:b]
            out.append(float((np.arange(a, b) * w).sum() / w.sum()))
    return np.array(out)


def stride_labels(kin: Kinematics, *, max_stride_s: float = 2.5) -> np.ndarray:
    """Gait cycles from the feet: rows (centre_frame, stride_frames, side), side 0 left, 1 right.

    A stride is the time from one swing of a foot to its next (one full gait
    cycle: two steps; between the two, each foot touches down once). It is
    kept only when the other foot swings exactly once within it, between a
    quarter and three quarters of the way (left and right alternate): a missed
    or a spurious swing, or a walker who stops, breaks that and is left out,
    as is a stride longer than ``max_stride_s``. Needs a left and a right foot
    found by name; otherwise no rows.
    """
    feet = {f.side: f for f in find_feet(kin) if f.side in ("left", "right")}
    if len(feet) < 2:
        return np.zeros((0, 3))
    instants = {side: swing_instants(kin, foot) for side, foot in feet.items()}
    rows = []
    for code, side in enumerate(("left", "right")):
        own, other = instants[side], instants["right" if side == "left" else "left"]
        for a, b in zip(own[:-1], own[1:]):
            if b - a > max_stride_s * kin.fps:
                continue
            inside = other[(other > a) & (other < b)]
            if inside.size == 1 and 0.25 <= (inside[0] - a) / (b - a) <= 0.75:
                rows.append((0.5 * (a + b), b - a, float(code)))
    return np.array(sorted(rows), dtype=np.float64).reshape(-1, 3)


# -- a few chains, fast ----------------------------------------------------------

def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of vectors [shape=(3, ...)], broadcasting (``np.cross`` with
    ``axis=0`` spends most of its time moving axes at these sizes; each
    component is written in place, not stacked: the same values)."""
    out = np.empty((3,) + np.broadcast_shapes(a.shape[1:], b.shape[1:]))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(a[j], b[k], out=out[i])
        out[i] -= a[k] * b[j]
    return out


def rotate_by_quat(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v [shape=(3, n)] rotated by unit quaternions q [shape=(4, n)], (x, y, z, w):
    ``v + w·t + u × t``, ``t = 2·u × v`` (u the vector part)."""
    u, w = q[:3], q[3]
    t = cross3(u, v)
    t *= 2.0
    out = w * t
    out += v
    out += cross3(u, t)
    return out


def chain_positions(motion: Motion, points: Sequence[int], data: object | None = None
                    ) -> np.ndarray:
    """World positions of some joints only: [shape=(n_frames, len(points), 3)].

    The same poses as :func:`forward_kinematics` (to rounding), computed only
    along the chains from the ROOTs to ``points`` (joint indices, no End
    Sites), with quaternion products instead of ``Rotation`` objects: the
    feet of a 31-joint skeleton need about a third of its joints, at a few
    milliseconds per thousand frames (a per-call stage can afford it).
    """
    pos, _ = chain_pose(motion, points, data)
    return pos


def chain_pose(motion: Motion, points: Sequence[int], data: object | None = None, *,
               rotations: Mapping[str, np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """World positions [shape=(n_frames, len(points), 3)] and world rotations,
    unit quaternions (x, y, z, w) [shape=(4, len(points), n_frames)], of some
    joints (see :func:`chain_positions`). The joints' local rotations are made
    in one call per Euler order and composed one tree depth at a time (a few
    hundred frames cost little; it is the count of NumPy calls that does).
    ``rotations``: local rotations already at hand by joint name, unit
    quaternions [shape=(4, n_frames)] of the same angles as ``data``'s (a
    retime's undo makes them: :func:`motioncore.pose_signals.from_pose_signals_and_rotations`),
    used instead of converting those joints' angles again."""
    skeleton, x = _posable(motion, data)
    joints = skeleton.joints
    need: set[int] = set()
    for k in points:
        while k is not None and k not in need:
            need.add(k)
            k = joints[k].parent
    n = x.shape[1]
    if not points:
        return np.zeros((n, 0, 3)), np.zeros((4, 0, n))
    depth: dict[int, int] = {}
    for k in sorted(need):  # file order: a parent comes before its children
        parent = joints[k].parent
        depth[k] = 0 if parent is None else depth[parent] + 1
    # Tree depth first, then file order: each depth is one contiguous span of the
    # working arrays, and (for chains side by side, e.g. two legs) so are its
    # parents, so a depth reads and writes views, not copies.
    chain = sorted(need, key=lambda k: (depth[k], k))
    at = {k: i for i, k in enumerate(chain)}
    row = {name: i for i, name in enumerate(motion.channels)}
    offsets = np.array([joints[k].offset for k in chain], dtype=np.float64).T[:, :, None]  # (3, J, 1)
    q = _local_rotations(joints, chain, x, row, rotations or {})
    pos, rot = np.empty((3, len(chain), n)), np.empty_like(q)
    lo = 0
    while lo < len(chain):
        hi = lo
        while hi < len(chain) and depth[chain[hi]] == depth[chain[lo]]:
            hi += 1
        span = slice(lo, hi)
        local: np.ndarray = offsets[:, span]  # a joint's offset, or its position channels
        if any(joints[k].position_channels for k in chain[span]):
            local = np.repeat(local, n, axis=2)
            for i, k in enumerate(chain[span]):
                for c in joints[k].position_channels:
                    local[POSITION_CHANNELS.index(c), i] = x[row[f"{joints[k].name}.{c}"]]
        if depth[chain[lo]] == 0:
            pos[:, span], rot[:, span] = local, q[:, span]
        else:
            up = _span_of([at[joints[k].parent] for k in chain[span]])  # type: ignore[index]
            pos[:, span] = pos[:, up] + rotate_by_quat(rot[:, up], local)
            quat_mul(rot[:, up], q[:, span], out=rot[:, span])
        lo = hi
    sel = [at[k] for k in points]
    return (np.ascontiguousarray(pos[:, sel].transpose(0, 2, 1)).transpose(1, 2, 0),
            rot[:, sel])


def _span_of(idx: list[int]) -> slice | list[int]:
    """``idx`` as a slice where it is one (a run of consecutive indices, or one
    index repeated: a slice of one that broadcasts), else the list itself."""
    if all(i == idx[0] for i in idx):
        return slice(idx[0], idx[0] + 1)
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return idx


def _local_rotations(joints, chain: list[int], x: np.ndarray, row: dict[str, int],
                     given: Mapping[str, np.ndarray]) -> np.ndarray:
    """Each chain joint's local rotation, unit quaternions [shape=(4, joints, n_frames)]:
    ``given``'s where it has the joint; else one :func:`quat_from_euler` per
    Euler order of three axes; a joint of fewer axes, its axes' rotations one
    after another (none: the identity)."""
    n = x.shape[1]
    q = np.zeros((4, len(chain), n))
    q[3] = 1.0
    by_order: dict[str, list[int]] = {}
    for i, k in enumerate(chain):
        if joints[k].name in given:
            q[:, i] = given[joints[k].name]
        else:
            by_order.setdefault(joints[k].rotation_order, []).append(i)
    for order, idx in by_order.items():
        angles = np.array([[x[row[f"{joints[chain[i]].name}.{c}"]] for c in joints[chain[i]].channels
                            if c in ROTATION_CHANNELS] for i in idx])  # (joints, axes, n)
        if len(order) == 3:
            q[:, idx] = quat_from_euler(order, angles.transpose(1, 0, 2))
            continue
        for j, i in enumerate(idx):
            for axis, a in zip(order, angles[j]):
                half = 0.5 * np.radians(a)
                step = np.zeros((4, n))
                step["XYZ".index(axis)] = np.sin(half)
                step[3] = np.cos(half)
                q[:, i] = quat_mul(q[:, i], step)
    return q
