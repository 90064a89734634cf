"""End segments of a capture that are not its motion (issue 12).

Real files carry defects at their ends: a CMU cgspeed BVH starts with one
bind (T-) pose frame, and a PFNN capture ends with a jump into a pose held
after the capture was reset. Retimed with the clip, the bind pose is blended
into cycles and a held tail becomes a "cycle" of its own. :func:`find_clip_ends`
finds them with one rule, and :func:`retime` retimes only the motion between
them, keeping each end segment as it was: an outlier frame as itself, a held
pose held for the factor's share of time (:meth:`ClipEnds.out_lengths`), each
placed by :func:`placed_segment` from where the retimed motion starts or ends
and turned as it faces there, so a walk stretched ×2 does not jump back to
where the input's ended; a held tail's joints' angles continue the Euler
branch of the motion before it (:func:`continued_rotations`; a bind pose
frame stays bit for bit the input's).

Before a held tail, the retimed motion hands over to the input's own last
frames before the jump (:func:`best_splice`: the retimed frame pair nearest
an input pair, within about a cycle of the asked length, matched on
:func:`join_features`; the tail's hold absorbs the difference,
:func:`join_window`), so it ends on the input's last pose and the jump into
the tail is the input's. A cycle's retime ends on a pose of its cycles at
whatever phase the length gives, and the input's last frames may be no
cycle's pose (PFNN Flat04 slows to a stop before its reset): joined there,
the jump was another one, per joint coordinate up to 3.2× the input's.

The rule, on the joints' rotations (the root's excluded: its heading and path
move on their own): a step between two frames is scored in *ordinary steps*,
each joint's rotation step over that joint's median step, median over joints
(so one joint flipping its twist does not count, and a bind pose, where every
joint moves at once, does). An end segment is a run of at most
:data:`MAX_END_SHARE` of the clip's frames at either end that is

- cut from the motion by a jump of at least :data:`JUMP_STEPS` ordinary steps,
  and at least :data:`JUMP_OVER_MOTION` times the largest step inside the
  motion that is kept; and
- not motion itself: one frame (an outlier pose), or a pose held still (its
  own median step at most :data:`HELD_STEPS` ordinary steps).

On the corpus the jumps score 27–59 (the cgspeed bind poses) and 190 (the
PFNN jog's reset), against 15 for the largest step inside any motion.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .kinematics import forward_kinematics, heading_frame_positions
from .motion import Motion
from .pose_signals import (PoseSignals, RootMotion, _continuous_euler, _heading as _root_yaw,
                           _root_signals, _yaw_quat, euler_from_quat, quat_from_euler, quat_mul)

__all__ = ["ClipEnds", "find_clip_ends", "placed_segment", "continued_rotations", "held_frames", "signals_between", "join_window",
           "join_features", "best_splice", "JUMP_STEPS",
           "JUMP_OVER_MOTION", "HELD_STEPS", "MAX_END_SHARE"]

#: A jump is at least this many ordinary steps (module docstring).
JUMP_STEPS = 20.0
#: … and this many times the largest step of the motion it cuts off.
JUMP_OVER_MOTION = 4.0
#: A held pose moves at most this many ordinary steps per frame (median).
HELD_STEPS = 0.1
#: An end segment holds at most this share of the clip's frames.
MAX_END_SHARE = 0.1
# Fewer frames than this: no ordinary step to score against.
_MIN_FRAMES = 10


@dataclass(frozen=True)
class ClipEnds:
    """Where the motion lies in a clip: frames ``first`` … ``stop - 1``.

    ``head`` / ``tail``: what the frames before / after are (``"outlier"``,
    one frame; ``"held"``, a pose held after a jump; None: no such segment),
    and ``head_jump`` / ``tail_jump`` the jump that cuts each off, in
    ordinary steps.
    """

    n_frames: int
    first: int
    stop: int
    head: str | None = None
    tail: str | None = None
    head_jump: float = 0.0
    tail_jump: float = 0.0

    @property
    def n_motion(self) -> int:
        return self.stop - self.first

    def out_lengths(self, n_out: int) -> tuple[int, int]:
        """Output frames of the head and of the tail in an open retime of the
        clip to ``n_out`` frames: an outlier stays its one frame; a held pose
        is held ``n_out / n_frames`` times as long (at least a frame), so the
        motion between gets the factor asked for."""
        s = n_out / self.n_frames

        def length(kind: str | None, frames: int) -> int:
            if kind is None:
                return 0
            return frames if kind == "outlier" else max(1, round(s * frames))

        return length(self.head, self.first), length(self.tail, self.n_frames - self.stop)

    def segments(self) -> list[str]:
        """What each end segment is, in words."""
        parts = []
        if self.head is not None:
            parts.append(_segment_words(0, self.first - 1, self.head, self.head_jump, "first"))
        if self.tail is not None:
            parts.append(_segment_words(self.stop, self.n_frames - 1, self.tail, self.tail_jump,
                                        "last"))
        return parts

    def words(self, *, loop: bool, n_out: int | None = None, tail_frames: int | None = None) -> str:
        """``report.notes``: what the ends are and what was done with them
        (open: in an output of ``n_out`` frames; ``tail_frames``: the tail's
        output frames where the join moved them from :meth:`out_lengths`')."""
        head_out, tail_out = self.out_lengths(self.n_frames if n_out is None else n_out)
        tail_out = tail_out if tail_frames is None else tail_frames
        placed = " (placed where the retimed motion ends, turned as it faces)"
        kept = {"first": f", kept as {_frames(0, head_out - 1)}" if self.head == "outlier"
                else f", held for the first {head_out} frames (placed where the retimed motion "
                     "starts, turned as it faces)",
                "last": (f", kept as the last {tail_out} frames" if self.tail == "outlier"
                         else f", held for the last {tail_out} frames") + placed}
        ends = [e for e, k in (("first", self.head), ("last", self.tail)) if k is not None]
        parts = [w + (", left out of the loop" + (" (a loop cannot hold it)" if e == "last"
                                                  else "") if loop else kept[e])
                 for w, e in zip(self.segments(), ends)]
        what = "the loop is of" if loop else "the retime covers"
        return "; ".join(parts) + f"; {what} {_frames(self.first, self.stop - 1)}"


def _frames(lo: int, hi: int) -> str:
    return f"frame {lo}" if lo == hi else f"frames {lo}…{hi}"


def _segment_words(lo: int, hi: int, kind: str, jump: float, end: str) -> str:
    if kind == "outlier":
        pose = "a bind pose outlier" if end == "first" else "an outlier pose"
        return f"{_frames(lo, hi)} is {pose} ({jump:.0f} ordinary steps from the motion)"
    return f"{_frames(lo, hi)} are a held pose after a jump ({jump:.0f} ordinary steps)"


def _rotation_rows(pose: PoseSignals) -> np.ndarray | None:
    """Rows of the log-map joints in the signals [shape=(J, 3)]: degrees about a mean."""
    rows = [b.rows for b in pose.batches]
    return np.concatenate(rows) if rows else None


def _steps(x: np.ndarray, rows: np.ndarray, at: slice) -> np.ndarray:
    """Each joint's rotation step from the frames ``at`` to the next
    [shape=(J, frames in at)]; a slice, read from ``x`` as it is (a gather of
    frames, or a copy of the rows first, costs several times as much)."""
    start, stop, step = at.indices(x.shape[-1] - 1)
    d = x[rows, start + 1 : stop + 1 : step] - x[rows, start:stop:step]
    return np.sqrt((d * d).sum(axis=1))


def _ordinary(x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joints that move and each one's median step (over at most about 1024
    steps, evenly spread)."""
    every = slice(None, None, max(1, (x.shape[-1] - 1) // 1024))
    ordinary = np.median(_steps(x, rows, every), axis=1)
    moving = ordinary > 1e-9
    return rows[moving], ordinary[moving]


def _scores(x: np.ndarray, rows: np.ndarray, ordinary: np.ndarray, *at: slice) -> np.ndarray:
    """The steps from the frames ``at`` in ordinary steps (module docstring)."""
    steps = np.concatenate([_steps(x, rows, a) for a in at], axis=1)
    return np.median(steps / ordinary[:, None], axis=0)


def _moving_rows(x: np.ndarray, pose: PoseSignals | None) -> tuple[np.ndarray, np.ndarray] | None:
    rows = _rotation_rows(pose) if pose is not None and x.shape[1] >= 2 else None
    if rows is None:
        return None
    rows, ordinary = _ordinary(x, rows)
    return (rows, ordinary) if rows.size else None


def step_scores(x: np.ndarray, pose: PoseSignals) -> np.ndarray | None:
    """Each frame-to-frame step [shape=(n_frames - 1,)] in ordinary steps (module
    docstring), from the log-map rows of ``x`` (:func:`to_pose_signals`'s
    signals); None without a log-map joint that moves."""
    moving = _moving_rows(x, pose)
    return None if moving is None else _scores(x, *moving, slice(None))


def _segment_kind(own_steps: np.ndarray) -> str | None:
    """"outlier" (one frame), "held" (still), or None (it moves: motion)."""
    if own_steps.size == 0:
        return "outlier"
    return "held" if float(np.median(own_steps)) <= HELD_STEPS else None


def _end_cut(r: np.ndarray, longest: int) -> tuple[int, str, float] | None:
    """The head segment of scores ``r`` (reverse them for the tail): its length,
    kind and jump, or None. The largest jump within reach that qualifies."""
    reach = min(longest, r.size)
    for k in np.argsort(r[:reach])[::-1]:
        if r[k] < JUMP_STEPS:
            return None
        kind = _segment_kind(r[:k])
        if kind is not None:
            return int(k) + 1, kind, float(r[k])
    return None


def find_clip_ends(x: np.ndarray, pose: PoseSignals | None) -> ClipEnds | None:
    """The end segments of a clip (module docstring), or None if it has none.

    x : np.ndarray [shape=(n_channels, n_frames)], the continuous signals of
        :func:`motioncore.pose_signals.to_pose_signals`; pose: their undo
        (None, bare rows: no joints to read, no segments).
    """
    n = x.shape[1]
    moving = _moving_rows(x, pose) if n >= _MIN_FRAMES else None
    if moving is None:
        return None
    longest = max(1, int(MAX_END_SHARE * n))
    at_ends = (slice(0, longest), slice(n - 1 - longest, n - 1))
    if _scores(x, *moving, *at_ends).max() < JUMP_STEPS:  # the common case: no jump at an end
        return None
    r = _scores(x, *moving, slice(None))
    head = _end_cut(r, longest)
    tail = _end_cut(r[::-1], longest)
    first = head[0] if head is not None else 0
    stop = n - tail[0] if tail is not None else n
    inside = r[first : stop - 1]
    biggest = float(inside.max()) if inside.size else 0.0
    if head is not None and head[2] < JUMP_OVER_MOTION * biggest:
        head, first = None, 0
    if tail is not None and tail[2] < JUMP_OVER_MOTION * biggest:
        tail, stop = None, n
    if head is None and tail is None:
        return None
    return ClipEnds(n_frames=n, first=first, stop=stop,
                    head=None if head is None else head[1],
                    tail=None if tail is None else tail[1],
                    head_jump=0.0 if head is None else head[2],
                    tail_jump=0.0 if tail is None else tail[2])


def signals_between(x: np.ndarray, pose: PoseSignals, raw: np.ndarray, ends: ClipEnds
                    ) -> tuple[np.ndarray, PoseSignals]:
    """The continuous signals of the motion between the end segments, and their
    undo, from the whole clip's (``x``, ``pose`` of :func:`to_pose_signals` on
    ``raw`` [shape=(n_channels, n_frames)]) instead of a second conversion.

    The log-map rows are the whole clip's, about its means (a bind pose frame
    or a held tail moves a mean by 0.1-2.4 degrees on the corpus; a far
    joint's minimax centre, by up to 21); Euler rows are unwrapped onto the
    motion's own first frame, and the root's rows (velocity, turning) are made
    anew from the motion's frames, so no rate carries the jump.
    """
    first, stop = ends.first, ends.stop
    data = raw[:, first:stop]
    xi = x[:, first:stop].copy()
    rows = pose.euler_rows
    if rows.size:
        xi[rows] -= 360.0 * np.round((xi[rows, :1] - data[rows, :1]) / 360.0)
    root = pose.root
    if root is not None:
        px, _, pz = root.pos_rows
        root = replace(root, start_xz=(float(data[px, 0]) if px >= 0 else 0.0, float(data[pz, 0]) if pz >= 0 else 0.0),
                       start_heading=_heading(data[list(root.rot.rows), 0], root) if root.rot is not None else 0.0)
        _root_signals(xi, data, root, pose.fps)
    first_frame = np.array(data[:, 0], dtype=np.float64, copy=True)
    first_frame.setflags(write=False)
    return xi, replace(pose, root=root, first_frame=first_frame)


def held_frames(segment: np.ndarray, k: int) -> np.ndarray:
    """A segment [shape=(c, m)] played over ``k`` frames by nearest frame (a
    held pose, so no blend is needed), from its first frame."""
    m = segment.shape[1]
    if k == m:
        return segment
    return segment[:, np.minimum(np.arange(k) * m // k, m - 1)]


def _heading(degrees: np.ndarray, root: RootMotion) -> float:
    """The root's yaw (radians) at one frame's rotation angles [shape=(3,)]."""
    assert root.rot is not None
    return float(_root_yaw(quat_from_euler(root.rot.order, degrees[:, None]))[0])


def continued_rotations(segment: np.ndarray, anchor: np.ndarray, pose: PoseSignals) -> np.ndarray:
    """A segment [shape=(c, k)] whose joints' Euler angles (the root's aside)
    are the same rotations on the branch that continues from ``anchor``
    [shape=(c,)]: each joint's triple, ``(a, b, c)`` or ``(a+180, 180−b, c+180)``,
    and its turns of 360°, nearest the frame before. A retime writes its own
    branch (a forearm near gimbal lock: Flat04's right forearm's Y at 150°
    where the input's same pose reads 57°), so the input's frames put beside
    it would jump in the channels where the pose does not."""
    seg = segment.copy()
    for b in pose.batches:
        primary = euler_from_quat(b.order, quat_from_euler(b.order, seg[b.rows].transpose(1, 0, 2)))
        continued = _continuous_euler(primary, anchor[b.rows].T).transpose(1, 0, 2)
        # on the input's own branch: its angles bit for bit (not their round trip)
        seg[b.rows] = np.where(np.abs(continued - seg[b.rows]) <= 1e-6, seg[b.rows], continued)
    rows = pose.euler_rows
    if rows.size and seg.shape[1]:
        seg[rows] -= 360.0 * np.round((seg[rows, :1] - anchor[rows, None]) / 360.0)
    return seg


def placed_segment(segment: np.ndarray, anchor_in: np.ndarray, anchor_out: np.ndarray,
                   root: RootMotion | None, pose: PoseSignals | None = None) -> np.ndarray:
    """An end segment [shape=(c, k)] moved with the motion next to it.

    ``anchor_in`` [shape=(c,)] is the input's frame of the motion beside the
    segment, ``anchor_out`` the retimed motion's. The segment is turned about
    +Y by how far ``anchor_out`` faces from ``anchor_in`` (the root's rotation
    composed with that yaw, its Euler angles continued from ``anchor_out``'s),
    and its root's horizontal offset from the anchor is turned by the same yaw
    and added to ``anchor_out``'s position: the jump into or out of the
    segment is the input's, seen from where the retimed motion is. ``pose``
    given: the other joints' angles continue from ``anchor_out``'s branch
    (:func:`continued_rotations`)."""
    if segment.shape[1] == 0:
        return segment
    seg = segment if pose is None else continued_rotations(segment, anchor_out, pose)
    if root is None:
        return seg
    seg = seg.copy() if seg is segment else seg
    px, _, pz = root.pos_rows
    turn = 0.0
    if root.rot is not None:
        rows = list(root.rot.rows)
        turn = _heading(anchor_out[rows], root) - _heading(anchor_in[rows], root)
        turn = (turn + np.pi) % (2.0 * np.pi) - np.pi
    if abs(turn) > 1e-9:
        yaw = _yaw_quat(np.full(seg.shape[1], turn))
        q = quat_mul(yaw, quat_from_euler(root.rot.order, seg[rows]))  # type: ignore[union-attr]
        e = euler_from_quat(root.rot.order, q)[:, None, :]  # type: ignore[union-attr]
        seg[rows] = _continuous_euler(e, anchor_out[rows][:, None])[:, 0, :]
    c, s = np.cos(turn), np.sin(turn)
    dx = seg[px] - anchor_in[px] if px >= 0 else 0.0
    dz = seg[pz] - anchor_in[pz] if pz >= 0 else 0.0
    if px >= 0:
        seg[px] = anchor_out[px] + c * dx + s * dz
    if pz >= 0:
        seg[pz] = anchor_out[pz] - s * dx + c * dz
    return seg


def join_window(n_inner: int, tail_out: int, span: int, most: int) -> tuple[int, int]:
    """How long the motion before a held tail of ``tail_out`` output frames may
    be instead of ``n_inner`` frames: ``(lo, hi)`` (:func:`best_splice` picks).
    The window spans about ``span`` frames (a cycle), at most half of it past
    ``n_inner`` and short of the tail's last frame, never past ``most`` frames
    (the retime's factor range) and never dropping more than a quarter of the
    motion."""
    later = max(0, min(span // 2, tail_out - 1, most - n_inner))
    earlier = max(0, min(span - later, n_inner // 4))
    return n_inner - earlier, n_inner + later


def join_features(data: np.ndarray, motion: Motion | None, pose: PoseSignals | None) -> np.ndarray:
    """What a splice is matched on, per frame of ``data`` [shape=(c, k)] →
    [shape=(k, f)]. With a skeleton: the points' positions in the root's heading
    frame (forward kinematics, the pose-space figures' frame), the root's
    height, and each joint's rotation (a twist about a bone moves no point) as
    a point a bone's length (median offset) from the joint, so that a turn of
    θ there counts as moving a point by that length × θ. Without one, the
    rotations alone, in degrees. Quaternions take the sign of the last
    frame's, so the frames compared (near that pose) meet on one side."""
    length, parts = float(np.degrees(1.0)), []
    if motion is not None and motion.skeleton is not None:
        local = heading_frame_positions(forward_kinematics(motion, data))
        offsets = np.linalg.norm([j.offset for j in motion.skeleton.joints], axis=1)
        length = float(np.median(offsets[offsets > 0])) if (offsets > 0).any() else 1.0
        parts.append(local.reshape(local.shape[0], -1))
        if pose is not None and pose.root is not None and pose.root.pos_rows[1] >= 0:
            parts.append(data[pose.root.pos_rows[1]][:, None])
    for batch in pose.batches if pose is not None else ():
        q = quat_from_euler(batch.order, data[batch.rows].transpose(1, 0, 2))  # (4, J, k)
        q *= np.where((q * q[:, :, -1:]).sum(axis=0) < 0.0, -1.0, 1.0)
        parts.append(2.0 * length * q.reshape(-1, q.shape[-1]).T)
    if pose is not None and pose.euler_rows.size:
        rad = np.radians(data[pose.euler_rows]).T
        parts.append(length * np.concatenate([np.cos(rad), np.sin(rad)], axis=1))
    return np.concatenate(parts, axis=1) if parts else np.zeros((data.shape[1], 0))


def _sq_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances between the rows of ``a`` [shape=(m, f)] and ``b`` [shape=(k, f)]."""
    return np.maximum((a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T, 0.0)


def best_splice(out_features: np.ndarray, j0: int, in_features: np.ndarray, i0: int, stop: int,
                lengths: tuple[int, int], prefer: int) -> tuple[int, int]:
    """Where a retimed motion hands over to the input's own last frames before
    the jump into a held tail: ``(j, i)``, keep the retimed frames ``:j`` and
    then the input's ``i:stop`` (none where ``i == stop``), so the motion ends
    on the input's last pose and the jump is the input's.

    ``out_features`` [shape=(m, f)] are the retimed frames ``j0 - 2`` on,
    ``in_features`` [shape=(k, f)] the input's ``i0 - 2 … stop - 1``. The pair
    ``(j, i)`` is the one whose retimed frames ``j - 2, j - 1`` are nearest the
    input's ``i - 2, i - 1`` (so the step into frame ``i`` is the input's, in
    its direction too), among those whose length ``j + stop - i`` lies within
    ``lengths``; of pairs within 5% of the nearest, the length nearest ``prefer``.
    """
    d = _sq_distances(out_features, in_features)
    cost = d[1:, 1:] + d[:-1, :-1]  # [a, b]: j = j0 + a, i = i0 + b
    j = j0 + np.arange(cost.shape[0])[:, None]
    i = i0 + np.arange(cost.shape[1])[None, :]
    length = j + stop - i
    cost = np.where((length >= lengths[0]) & (length <= lengths[1]), cost, np.inf)
    near = np.flatnonzero(cost <= 1.05 * cost.min() + 1e-12)
    pick = near[np.argmin(np.abs(length.ravel()[near] - prefer))]
    a, b = np.unravel_index(pick, cost.shape)
    return int(j0 + a), int(i0 + b)
