"""A motion as continuous signals that any linear operation may process, and the undo.

Retiming, looping and filtering mix frames: an output frame is a weighted sum
of input frames. A weighted sum of Euler triples is not a mix of rotations
(near gimbal lock, or where a heading winds through ±180°), and a weighted sum
of world positions moves a walker on a circle off its circle. So before any
method runs, :func:`to_pose_signals` rewrites the rows of a motion in place
(same shape, same row order, so every per-row tool still applies):

- **a joint with three rotation channels**: the log map of its rotation
  relative to its mean rotation over the clip, ``log(M⁻¹·R(t))`` as a rotation
  vector in **degrees**, written in the joint's three rotation rows (a sum of
  such vectors is a mix on the rotation group, far from the log's ±180° wrap
  for any joint that stays within 150° of its mean; a joint that does not,
  such as an arm whose twist the capture flips for a while, is taken relative
  to its minimax centre instead, the rotation its farthest frame is nearest
  to, and keeps its unwrapped Euler angles only if even that is over 150°);
- **the root** (the first joint whose position channels move, with three of
  them), as a game engine sees it. Its rotation is split ``R = Ryaw(h)·T``
  into the heading ``h`` (yaw about +Y, world up) and the tilt ``T`` (no yaw
  left); its position into the height and the horizontal step in the heading
  frame. Written as: X/Z position rows ← forward (heading-frame Z) and
  sideways (heading-frame X) velocity, units/s; Y position row ← height; the
  rotation rows ← tilt rotation vector x and z (degrees) and the turning rate
  ``dh/dt`` (deg/s, in the Y rotation row);
- everything else (non-root positions, joints with one or two rotation
  channels as unwrapped Euler angles) stays a plain scalar.

:func:`from_pose_signals` undoes it for any number of frames: the heading is
integrated from the turning rate, the path from the heading-frame velocity,
rotations come back as quaternions and are written in each joint's own Euler
order on the branch that follows the one before in time, starting on the
input's first frame (no 360° jumps). Round trip: ``from(to(x)) == x`` to
rounding (about 1e-12 relative).

Shapes: data (n_channels, n_frames), time last; degrees for rotation rows.

The quaternion arithmetic is plain NumPy on component-first arrays (``q[0:3]``
the vector part x, y, z and ``q[3]`` the scalar w, as scipy orders them, any
trailing shape such as (n_joints, n_frames)), checked against
``scipy.spatial.transform.Rotation`` in the tests. Every joint sharing an Euler
order is converted in one batch, about 20 000 rotations at a time (a chunk stays
in the CPU's cache). On one such chunk (14 400 rotations) scipy 1.17 takes 40 ms
for ``from_euler`` (1.6 ms here), 3.0 ms for ``as_euler`` (0.84), 0.36 ms for
``from_rotvec`` (0.26) and 6.0 ms for ``as_rotvec`` (0.26). What is left of a
round trip's cost is mostly float64 libm calls (sin, tan, arctan: about 10 ns a
value each, where a multiply costs under 1 ns), so they are kept to one tangent
per angle for its sine and cosine (:func:`_sin_cos`) and an arctan for each
arctan2 (:func:`_atan2`); the products by a joint's mean (and the mean's
scatter matrix) are 4 × 4 BLAS products per joint.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from .rotations import JointRotation, closest_euler_branch, joint_rotations, nearest_euler_branch

__all__ = ["PoseSignals", "RootMotion", "to_pose_signals", "from_pose_signals",
           "from_pose_signals_and_rotations",
           "root_motion_joint", "root_path_end", "BranchChange", "loop_on_first_branch"]

# A joint whose rotation leaves its reference (its mean, else its minimax
# centre) by more than this (degrees) keeps its unwrapped Euler angles: its
# log map would come near the ±180° wrap.
_MAX_LOG_DEG = 150.0

# The products np.radians and np.degrees compute (bit for bit), spelt as products
# on the rotation rows: NumPy's multiply is vectorised and those two loops are
# not, at five times the cost.
_RAD_PER_DEG = np.pi / 180.0
_DEG_PER_RAD = 180.0 / np.pi


# ---------------------------------------------------------------------------
# quaternions, component first: q [shape=(4, ...)] = (x, y, z, w)
# ---------------------------------------------------------------------------
def quat_mul(p: np.ndarray, q: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product ``p·q`` (rotation q first, then p), broadcasting; into
    ``out`` [shape=(4, ...)] if given (not p or q)."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    if out is None:
        out = np.empty((4,) + np.broadcast_shapes(px.shape, qx.shape))
    ox, oy, oz, ow = out
    np.multiply(pw, qx, out=ox); ox += px * qw; ox += py * qz; ox -= pz * qy
    np.multiply(pw, qy, out=oy); oy -= px * qz; oy += py * qw; oy += pz * qx
    np.multiply(pw, qz, out=oz); oz += px * qy; oz -= py * qx; oz += pz * qw
    np.multiply(pw, qw, out=ow); ow -= px * qx; ow -= py * qy; ow -= pz * qz
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.concatenate([-q[:3], q[3:]])


def left_matrices(p: np.ndarray) -> np.ndarray:
    """The 4 × 4 matrices [shape=(J, 4, 4)] of ``q ↦ p·q`` for quaternions p [shape=(4, J)]:
    ``left_matrices(p) @ q`` is :func:`quat_mul` ``(p, q)`` for q [shape=(J, 4, n)],
    joint first (one small matrix product per joint instead of 28 array passes)."""
    x, y, z, w = p
    rows = np.array([[w, -z, y, x], [z, w, -x, y], [-y, x, w, z], [-x, -y, -z, w]])  # (4, 4, J)
    return np.ascontiguousarray(rows.transpose(2, 0, 1))


def _mul_axis(p: np.ndarray, axis: int, s: np.ndarray, c: np.ndarray, out: np.ndarray) -> None:
    """``out ← p·q`` for q the rotation about one axis (``q[axis] = s``, ``q[3] = c``,
    the rest 0): :func:`quat_mul`'s sums without their zero terms (the same
    values). ``out`` must not be ``p``."""
    px, py, pz, pw = p
    if axis == 0:
        np.multiply(pw, s, out=out[0]); out[0] += px * c
        np.multiply(py, c, out=out[1]); out[1] += pz * s
        np.multiply(pz, c, out=out[2]); out[2] -= py * s
        np.multiply(pw, c, out=out[3]); out[3] -= px * s
    elif axis == 1:
        np.multiply(px, c, out=out[0]); out[0] -= pz * s
        np.multiply(pw, s, out=out[1]); out[1] += py * c
        np.multiply(px, s, out=out[2]); out[2] += pz * c
        np.multiply(pw, c, out=out[3]); out[3] -= py * s
    else:
        np.multiply(px, c, out=out[0]); out[0] += py * s
        np.multiply(py, c, out=out[1]); out[1] -= px * s
        np.multiply(pw, s, out=out[2]); out[2] += pz * c
        np.multiply(pw, c, out=out[3]); out[3] -= pz * s


def _sin_cos(angle: np.ndarray, sin_out: np.ndarray, cos_out: np.ndarray) -> None:
    """``sin_out, cos_out ← sin(angle), cos(angle)`` [any shape, radians] from one
    tangent, ``t = tan(angle/2)``: ``sin = 2t/(1 + t²)``, ``cos = (1 − t)(1 + t)/(1 + t²)``.

    NumPy's float64 sin, cos and tan cost about 10 ns a value each (on the
    project's x86-64 machines), an in-cache multiply well under 1 ns: one call
    instead of two for the cost of seven products. (On arrays far larger than the
    cache those seven passes cost as much as the call they save: the callers
    convert chunks of about 20 000 rotations.) Within a few ulp of ``np.sin`` and
    ``np.cos`` (absolute); ``(1 − t)(1 + t)`` rather than ``1 − t²`` keeps the
    cosine's rounding absolute where t nears ±1, and |t| ≤ tan(π/2 − ulp) ≈ 1.6e16
    never overflows t²."""
    t = np.multiply(angle, 0.5)
    np.tan(t, out=t)
    denom = t * t
    denom += 1.0
    np.multiply(t, 2.0, out=sin_out)
    sin_out /= denom
    np.subtract(1.0, t, out=cos_out)
    t += 1.0
    cos_out *= t
    cos_out /= denom


def quat_from_euler(order: str, degrees: np.ndarray) -> np.ndarray:
    """Intrinsic Euler ``order`` ("ZXY": R = Rz·Rx·Ry), angles [shape=(3, ...)] in degrees."""
    half = np.multiply(degrees, _RAD_PER_DEG)
    half *= 0.5
    axes = ["XYZ".index(a) for a in order]
    first = np.zeros((4,) + half.shape[1:])
    _sin_cos(half[0], first[axes[0]], first[3])
    s, c = np.empty_like(half[0]), np.empty_like(half[0])
    out = np.empty_like(first)
    # R1·R2 (R1 has two zero components: their products are exact zeros), then ·R3
    _sin_cos(half[1], s, c)
    _mul_axis(first, axes[1], s, c, out)
    _sin_cos(half[2], s, c)
    _mul_axis(out, axes[2], s, c, first)
    return first


def _atan2(y: np.ndarray, x: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """``np.arctan2(y, x)`` [any shape] as ``arctan(y/x)``, plus ±π (the sign of
    y) where x is negative (its sign bit: x = −0 too): NumPy's float64 arctan2
    costs about twice its arctan (on the project's x86-64 machines). Within an
    ulp of ``np.arctan2``; where the quotient is not a number (x = y = 0, both
    infinite, a nan) the value is ``np.arctan2``'s own. ``out`` must not be
    ``y`` or ``x``: their signs are read after the quotient is written."""
    if out is not None and (np.may_share_memory(out, y) or np.may_share_memory(out, x)):
        raise ValueError("_atan2: out must not share memory with y or x")
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.divide(y, x, out=out)
    np.arctan(out, out=out)
    negative = np.signbit(x)
    if negative.any():  # (else every turn is a zero of y's sign, and so is arctan's: nothing to add)
        turn = negative * np.pi  # (not np.add(…, where=): a masked loop costs half an arctan)
        out += np.copysign(turn, y, out=turn)
    nan = np.isnan(out)
    if nan.any():
        out[nan] = np.arctan2(y[nan], x[nan])
    return out


def _matrix_element(q: np.ndarray, a: int, b: int) -> np.ndarray:
    """Element (a, b) of the rotation matrix of unit quaternions q (a new array;
    in place after the first product: the same values, fewer temporaries)."""
    if a == b:
        o1, o2 = (c for c in range(3) if c != a)
        m = q[o1] * q[o1]
        m += q[o2] * q[o2]
        m *= -2.0
        m += 1.0
        return m
    c = 3 - a - b
    m = q[a] * q[b]
    if (a, b) in ((0, 1), (1, 2), (2, 0)):
        m -= q[c] * q[3]
    else:
        m += q[c] * q[3]
    m *= 2.0
    return m


def euler_from_quat(order: str, q: np.ndarray) -> np.ndarray:
    """Intrinsic Euler angles [shape=(3, ...)], degrees, of unit quaternions, the
    middle angle in [−90°, 90°] (scipy's primary triple for distinct axes)."""
    i, j, k = ("XYZ".index(a) for a in order)
    e = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    out = np.empty((3,) + q.shape[1:])
    a, b, c = out
    m_ik = _matrix_element(q, i, k)
    np.multiply(m_ik, e, out=b)
    np.clip(b, -1.0, 1.0, out=b)
    np.arcsin(b, out=b)
    m = _matrix_element(q, j, k)
    m *= -e
    _atan2(m, _matrix_element(q, k, k), out=a)
    m = _matrix_element(q, i, j)
    m *= -e
    _atan2(m, _matrix_element(q, i, i), out=c)
    # Gimbal lock (|b| = 90°): a and c turn about one axis; put it all in a.
    lock = np.abs(m_ik) > 1.0 - 1e-12
    if lock.any():
        a[...] = np.where(lock, np.arctan2(e * _matrix_element(q, k, j), _matrix_element(q, j, j)), a)
        c[lock] = 0.0
    out *= _DEG_PER_RAD
    return out


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors [shape=(3, ...)], radians, angle in [0, π] (the w ≥ 0 sign)."""
    w = np.abs(q[3])  # (of −q where w < 0: the sign is put back on the scale below)
    norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    # Half the angle, atan2(norm, |w|) in [0, π/2]: with |w| ≥ +0 it is arctan(norm/|w|)
    # (w = 0, a half turn: π/2), and arctan costs half of NumPy's arctan2.
    with np.errstate(divide="ignore"):
        scale = np.divide(norm, w)
    np.arctan(scale, out=scale)
    scale *= 2.0  # the angle
    small = norm <= 1e-12
    if small.any():
        scale = np.where(small, 2.0 / w, scale / np.where(small, 1.0, norm))
    else:
        scale /= norm
    scale *= np.where(q[3] < 0, -1.0, 1.0)  # (a product by ±1 is exact)
    return q[:3] * scale


def quat_exp(rotvec: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
    """Unit quaternions [shape=(4, ...)] of rotation vectors [shape=(3, ...)], radians;
    into ``out`` [shape=(4, ...)] if given."""
    angle = rotvec[0] * rotvec[0]
    angle += rotvec[1] * rotvec[1]
    angle += rotvec[2] * rotvec[2]
    np.sqrt(angle, out=angle)
    if out is None:
        out = np.empty((4,) + angle.shape)
    scale = np.empty_like(angle)
    _sin_cos(0.5 * angle, scale, out[3])
    # sin(θ/2)/θ, and its limit ½ (to 1e-17 below 1e-8 rad)
    small = angle < 1e-8
    if small.any():
        scale = np.where(small, 0.5, scale / np.where(small, 1.0, angle))
    else:
        scale /= angle
    np.multiply(rotvec, scale, out=out[:3])
    return out


def quat_mean(q: np.ndarray) -> np.ndarray:
    """Chordal L2 mean over the last axis (``Rotation.mean``): the top eigenvector
    of Σ q qᵀ, w ≥ 0. q [shape=(4, n_joints, n_frames)] → [shape=(4, n_joints)]."""
    by_joint = q.transpose(1, 0, 2)  # (J, 4, n): one BLAS product per joint
    scatter = np.matmul(by_joint, by_joint.transpose(0, 2, 1))
    _, vecs = np.linalg.eigh(scatter)
    mean = vecs[:, :, -1].T
    return np.where(mean[3] < 0, -mean, mean)


# Steps of the minimax centre's iteration (its reach is within a few degrees of
# the smallest by then: 87° against the mean's 150.6° on the PFNN run's arm).
_CENTRE_STEPS = 60


def _minimax_centre(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint, the rotation whose farthest frame is nearest (Bădoiu–Clarkson:
    from the mean, step 1/(k + 1) of the way to the farthest frame), the log
    map about it in degrees, and that farthest angle in degrees.
    q [shape=(4, n_joints, n_frames)] → ([shape=(4, n_joints)],
    [shape=(3, n_joints, n_frames)], [shape=(n_joints,)])."""
    centre = quat_mean(q)
    joints = np.arange(q.shape[1])
    for k in range(1, _CENTRE_STEPS + 1):
        rv = quat_log(quat_mul(quat_conj(centre)[:, :, None], q))
        farthest = (rv * rv).sum(axis=0).argmax(axis=-1)
        centre = quat_mul(centre, quat_exp(rv[:, joints, farthest] / (k + 1)))
    rv = np.degrees(quat_log(quat_mul(quat_conj(centre)[:, :, None], q)))
    return centre, rv, np.sqrt((rv * rv).sum(axis=0)).max(axis=-1)


def _yaw_quat(h: np.ndarray) -> np.ndarray:
    zero = np.zeros_like(h)
    return np.stack([zero, np.sin(0.5 * h), zero, np.cos(0.5 * h)])


def _unwrap_degrees(angles: np.ndarray) -> np.ndarray:
    """``np.unwrap(angles, period=360, axis=-1)``'s values (to ties at exactly
    ±180°), in place: the turns each step needs, their running sum (in
    integers: a running sum of floats costs about six times as much)."""
    steps = np.diff(angles, axis=-1)
    steps /= -360.0
    count = np.rint(steps).astype(np.int64)
    np.cumsum(count, axis=-1, out=count)
    np.multiply(count, 360.0, out=steps)
    del count
    angles[..., 1:] += steps
    return angles


def _wrapped_step(d: np.ndarray) -> np.ndarray:
    """|steps| [any shape] between primary angles (a, c in [−180°, 180°], b in
    [−90°, 90°], so |step| ≤ 360°) wrapped into [0°, 180°], in place: the step
    a 360° turn on either frame leaves."""
    np.abs(d, out=d)
    return np.minimum(d, 360.0 - d, out=d)


def _continuous_euler(primary: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Euler angles continuous in time from the primary triples [shape=(3, J, n)]
    (degrees), starting nearest ``start`` [shape=(3, J)]: each frame takes the
    triple, ``(a, b, c)`` or ``(a+180, 180−b, c+180)``, and the turns of 360°
    that follow the frame before (:func:`motioncore.rotations.closest_euler_branch`,
    batched over joints). ``primary`` (euler_from_quat's, the caller's own) is
    overwritten."""
    n = primary.shape[-1]
    # Fast path (most joints): the primary triples are continuous once unwrapped
    # (no wrapped step over 90°; none at all over 90° needs no unwrapping), and
    # the start lies on the primary branch.
    largest = np.zeros(primary.shape[1])
    rough = largest > 0.0
    wrapped = None  # every joint's wrapped steps, made when one is rough
    if n > 1:
        steps = np.diff(primary, axis=-1)
        np.abs(steps, out=steps)
        largest = steps.max(axis=(0, 2))
        rough = largest >= 90.0
        if rough.any():
            wrapped = _wrapped_step(steps)
            largest = wrapped.max(axis=(0, 2))
        del steps
    smooth = largest < 90.0
    alt0 = primary[:, :, 0] + np.array([180.0, 0.0, 180.0])[:, None]
    alt0[1] = 180.0 - primary[1, :, 0]
    d_prim = np.abs(np.remainder(primary[:, :, 0] - start + 180.0, 360.0) - 180.0).sum(axis=0)
    d_alt = np.abs(np.remainder(alt0 - start + 180.0, 360.0) - 180.0).sum(axis=0)
    smooth &= d_prim <= d_alt
    turns = 360.0 * np.round((start - primary[..., 0]) / 360.0)[..., None]
    rest = ~smooth
    chosen = _branch_by_branch(primary[:, rest], start[:, rest],
                               None if wrapped is None else wrapped[0::2][:, rest]) if rest.any() else None
    del wrapped
    wraps = smooth & rough
    if wraps.all():  # (unwrapping keeps the first frame, and so the turns)
        _unwrap_degrees(primary)
    elif wraps.any():
        primary[:, wraps] = _unwrap_degrees(primary[:, wraps])
    primary += turns
    if chosen is not None:
        primary[:, rest] = chosen
    return primary


def _branch_by_branch(primary: np.ndarray, start: np.ndarray, outer_steps: np.ndarray | None = None
                      ) -> np.ndarray:
    """:func:`_continuous_euler` choosing each frame's triple (near gimbal lock).
    ``outer_steps``: the wrapped steps of a and c [shape=(2, J, n − 1)] when the
    caller has them (:func:`_wrapped_step` of their differences: the same values)."""

    def turns(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.abs(np.remainder(u - v + 180.0, 360.0) - 180.0).sum(axis=0)

    n = primary.shape[-1]
    a, b, c = primary
    branch = np.zeros(primary.shape[1:], dtype=bool)
    if n > 1:
        # The crossed pair (t on one branch, t−1 on the other) is the closer one
        # exactly when |Δa| + |Δc| (each wrapped into [0°, 180°]) exceeds
        # 270° − max(|b_t|, |b_t−1|): rotations.closest_euler_branch's test on
        # the sums of three wrapped distances, in closed form for b ∈ [−90°, 90°].
        steps = _wrapped_step(np.diff(primary[0::2], axis=-1)) if outer_steps is None \
            else outer_steps
        tilt = np.abs(b)
        switch = steps[0] + steps[1] > 270.0 - np.maximum(tilt[..., 1:], tilt[..., :-1])
        np.logical_xor.accumulate(switch, axis=-1, out=branch[:, 1:])
    first_alt = np.stack([a[:, 0] + 180.0, 180.0 - b[:, 0], c[:, 0] + 180.0])
    branch ^= (turns(first_alt, start) < turns(primary[..., 0], start))[:, None]
    # The alternate triple (a + 180°, 180° − b, c + 180°) where the branch says so.
    half_turn = 180.0 * branch
    chosen = np.empty_like(primary)
    np.add(a, half_turn, out=chosen[0])
    np.copyto(chosen[1], b)
    np.subtract(180.0, b, out=chosen[1], where=branch)
    np.add(c, half_turn, out=chosen[2])
    if n > 1:
        chosen = _unwrap_degrees(chosen)
    chosen += 360.0 * np.round((start - chosen[..., 0]) / 360.0)[..., None]
    return chosen


# ---------------------------------------------------------------------------
# the layout
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class RootMotion:
    """Where the root's game-engine signals live and where they start.

    ``pos_rows`` (x, y, z; −1 where the joint has no such channel) and ``rot``
    (its JointRotation, or None without three rotation channels and X and Z
    positions: the velocity is then in world axes, no heading) index the
    motion's rows. ``start_xz`` and ``start_heading`` (radians) are the input's
    first frame, where integration starts.
    """

    joint: str
    pos_rows: tuple[int, int, int]
    rot: JointRotation | None
    start_xz: tuple[float, float]
    start_heading: float

    def rot_row(self, axis: str) -> int:
        assert self.rot is not None
        return self.rot.rows[self.rot.order.index(axis)]


@dataclass(frozen=True)
class _Batch:
    """Joints sharing one Euler order, converted together: ``rows`` [shape=(J, 3)]
    in order's axis order, ``means`` [shape=(4, J)] and ``left`` [shape=(J, 4, 4)],
    their :func:`left_matrices` (the undo multiplies by them). ``wide``: the
    joints whose reference is not their mean but their minimax centre (their
    rotation strays too far from the mean, :func:`_minimax_centre`). ``moving``:
    the indices of the joints whose angles change over the clip, and
    ``still_rows`` [shape=(3·k,)] the rows of the others (None: every joint
    moves): a still joint is its mean on every frame, its log map 0 (to
    rounding), and so is any mix of its frames, so the undo writes its input
    angles instead of converting them (issue 14: six of the CMU walk's 30)."""

    order: str
    joints: tuple[JointRotation, ...]
    rows: np.ndarray
    means: np.ndarray
    left: np.ndarray
    wide: tuple[str, ...] = ()
    moving: np.ndarray | None = None
    still_rows: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class PoseSignals:
    """What :func:`from_pose_signals` needs to undo :func:`to_pose_signals`.

    ``batches`` (log-map joints by Euler order, their rows holding degrees of
    rotation vector about their mean), ``euler_rows`` (unwrapped Euler rows),
    ``root`` and ``first_frame`` (the input's first frame, where Euler
    continuity starts).
    """

    channels: tuple[str, ...]
    fps: float
    batches: tuple[_Batch, ...]
    euler_rows: np.ndarray
    root: RootMotion | None
    first_frame: np.ndarray  # (n_channels,)

    @property
    def logmap(self) -> tuple[JointRotation, ...]:
        return tuple(jr for b in self.batches for jr in b.joints)

    @property
    def wide(self) -> tuple[JointRotation, ...]:
        """The log-map joints referred to their minimax centre (``_Batch.wide``)."""
        return tuple(jr for b in self.batches for jr in b.joints if jr.joint in b.wide)

    @property
    def rate_rows(self) -> np.ndarray:
        """Rows that hold a rate (velocity, turning): a cadence-changing method
        scales them by the time-scale factor to keep the path's length."""
        if self.root is None:
            return np.zeros(0, dtype=np.intp)
        rows = [r for r in (self.root.pos_rows[0], self.root.pos_rows[2]) if r >= 0]
        if self.root.rot is not None:
            rows.append(self.root.rot_row("Y"))
        return np.array(sorted(rows), dtype=np.intp)


def root_motion_joint(data: np.ndarray, channels: tuple[str, ...]) -> str | None:
    """The joint that carries the root motion: the first with position channels
    of which one moves (a static ROOT above moving hips, as in Bandai-Namco's
    ``joint_Root``, passes it on), else the first with position channels."""
    first = None
    for joint in dict.fromkeys(name.rpartition(".")[0] for name in channels):
        rows = [i for i, c in enumerate(channels)
                if c.rpartition(".")[0] == joint and c.endswith("position")]
        if not rows:
            continue
        if first is None:
            first = joint
        if np.ptp(data[rows], axis=1).max() > 0:
            return joint
    return first


def _joints_per_chunk(n_frames: int) -> int:
    """Joints converted together: temporaries of about 20 000 rotations (a
    fraction of a long clip's size, and within the CPU's cache reach)."""
    return max(1, 20_000 // max(n_frames, 1))


def _heading(q: np.ndarray) -> np.ndarray:
    """Heading h (radians, unwrapped) with ``q = Ryaw(h)·T``, T without yaw:
    the twist about world +Y of each quaternion, ``2·atan2(q_y, q_w)``."""
    return np.unwrap(2.0 * np.arctan2(q[1], q[3]))


def _euler_rows(data: np.ndarray, jr: JointRotation) -> np.ndarray:
    """(3, n) angles in the joint's order (three rotation channels)."""
    return data[list(jr.rows)]


def _steps(values: np.ndarray) -> np.ndarray:
    """Forward differences, same length as ``values``: the step after the last
    frame (not in the clip, and unused by the undo) is where the steps before
    it lead (quadratic), so a clip whose next frame is its first has no kink."""
    if values.shape[-1] < 2:
        return np.zeros_like(values)
    d = np.diff(values, axis=-1)
    last = 3.0 * d[..., -1:] - 3.0 * d[..., -2:-1] + d[..., -3:-2] if d.shape[-1] >= 3 \
        else d[..., -1:]
    return np.concatenate([d, last], axis=-1)


def _integrate(start: float, steps: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_steps`: ``start`` then the running sum of the steps."""
    out = np.empty_like(steps)
    out[0] = start
    np.cumsum(steps[:-1], out=out[1:])
    out[1:] += start
    return out


def _root_of(data: np.ndarray, channels: tuple[str, ...],
             joints: dict[str, JointRotation]) -> RootMotion | None:
    joint = root_motion_joint(data, channels)
    if joint is None:
        return None
    pos = {c.rpartition(".")[2][0]: i for i, c in enumerate(channels)
           if c.rpartition(".")[0] == joint and c.endswith("position")}
    rot = joints.get(joint)
    if rot is not None and (rot.axes_used != 3 or "X" not in pos or "Z" not in pos):
        rot = None
    h0 = float(_heading(quat_from_euler(rot.order, _euler_rows(data[:, :1], rot)))[0]) \
        if rot is not None else 0.0
    rows = tuple(pos.get(a, -1) for a in "XYZ")
    return RootMotion(joint=joint, pos_rows=rows, rot=rot,  # type: ignore[arg-type]
                      start_xz=tuple(float(data[r, 0]) if r >= 0 else 0.0  # type: ignore[arg-type]
                                     for r in (rows[0], rows[2])),
                      start_heading=h0)


def to_pose_signals(data: np.ndarray, channels: tuple[str, ...], *, fps: float
                    ) -> tuple[np.ndarray, PoseSignals]:
    """Continuous signals [shape=(n_channels, n_frames)] of a motion, and their undo.

    ``data`` is never modified. See the module docstring for what each row holds.
    """
    x = np.array(data, dtype=np.float64, copy=True)
    n = x.shape[1]
    joints = {jr.joint: jr for jr in joint_rotations(channels)}
    root = _root_of(x, channels, joints) if n >= 2 else None
    by_order: dict[str, list[JointRotation]] = {}
    euler_rows: list[int] = []
    for jr in joints.values():
        if root is not None and root.rot is jr:
            continue
        if jr.axes_used != 3 or n < 2:
            euler_rows.extend(jr.rows)
        else:
            by_order.setdefault(jr.order, []).append(jr)
    batches = []
    step = _joints_per_chunk(n)
    chunks = [(order, group[lo : lo + step]) for order, group in by_order.items()
              for lo in range(0, len(group), step)]
    for order, group in chunks:
        rows = np.array([jr.rows for jr in group], dtype=np.intp)  # (J, 3)
        quats = quat_from_euler(order, data[rows].transpose(1, 0, 2))  # (4, J, n)
        means = quat_mean(quats)
        # M⁻¹·R(t), one 4 × 4 BLAS product per joint (as the undo multiplies by M)
        about = np.matmul(left_matrices(quat_conj(means)), quats.transpose(1, 0, 2))
        rv = quat_log(about.transpose(1, 0, 2))
        del about
        rv *= _DEG_PER_RAD  # (3, J, n), degrees
        far = np.sqrt((rv * rv).sum(axis=0)).max(axis=-1) > _MAX_LOG_DEG
        wide = np.zeros(0, dtype=np.intp)
        if far.any():
            # Far from its mean (an arm whose twist flips for a stretch of the
            # capture): the rotation the clip's farthest frame is nearest to.
            idx = np.flatnonzero(far)
            centres, about, reach = _minimax_centre(quats[:, idx])
            near = reach <= _MAX_LOG_DEG
            kept = idx[near]
            if kept.size:
                means[:, kept] = centres[:, near]
                rv[:, kept] = about[:, near]
                far[kept] = False
                wide = kept
        for jr in (g for g, f in zip(group, far) if f):
            euler_rows.extend(jr.rows)
        keep = ~far
        if keep.any():
            still = np.ptp(data[rows[keep]], axis=-1).max(axis=-1) == 0.0
            rv[:, np.flatnonzero(keep)[still]] = 0.0  # (the identity about its mean, exactly)
            x[rows[keep]] = rv[:, keep].transpose(1, 0, 2)
            batches.append(_Batch(order, tuple(g for g, k in zip(group, keep) if k),
                                  rows[keep], means[:, keep], left_matrices(means[:, keep]),
                                  wide=tuple(group[i].joint for i in wide),
                                  moving=np.flatnonzero(~still) if still.any() else None,
                                  still_rows=rows[keep][still].ravel() if still.any() else None))
    if euler_rows:
        x[euler_rows] = np.unwrap(x[euler_rows], period=360.0, axis=-1)
    if root is not None:
        _root_signals(x, data, root, fps)
    first = np.array(data[:, 0], dtype=np.float64, copy=True)
    first.setflags(write=False)
    return x, PoseSignals(channels=tuple(channels), fps=float(fps), batches=tuple(batches),
                          euler_rows=np.array(sorted(euler_rows), dtype=np.intp),
                          root=root, first_frame=first)


def _root_signals(x: np.ndarray, data: np.ndarray, root: RootMotion, fps: float) -> None:
    """The root's rows of ``x`` ← velocity (heading frame), height, tilt, turning rate."""
    px, _, pz = root.pos_rows
    zero = np.zeros(x.shape[1])
    step_x = _steps(data[px]) if px >= 0 else zero
    step_z = _steps(data[pz]) if pz >= 0 else zero
    side, fwd = step_x, step_z
    if root.rot is not None:
        quats = quat_from_euler(root.rot.order, _euler_rows(data, root.rot))
        h = _heading(quats)
        turn = _steps(h)
        tilt = quat_log(quat_mul(_yaw_quat(-h), quats))
        mid = h + 0.5 * turn
        c, s = np.cos(mid), np.sin(mid)
        # world step → heading frame: rotate by −h about +Y
        side, fwd = c * step_x - s * step_z, s * step_x + c * step_z
        x[root.rot_row("X")] = np.degrees(tilt[0])
        x[root.rot_row("Y")] = np.degrees(turn) * fps
        x[root.rot_row("Z")] = np.degrees(tilt[2])
    if px >= 0:
        x[px] = side * fps
    if pz >= 0:
        x[pz] = fwd * fps


def from_pose_signals(signals: np.ndarray, pose: PoseSignals, *, out: np.ndarray | None = None
                      ) -> np.ndarray:
    """Euler/position data [shape=(n_channels, n_frames)] back from signals of any length.

    ``signals`` is not modified unless it is passed as ``out`` too (in place:
    the caller owns it). Rates are integrated at ``pose.fps``.
    """
    return from_pose_signals_and_rotations(signals, pose, (), out=out)[0]


def from_pose_signals_and_rotations(signals: np.ndarray, pose: PoseSignals, joints: Collection[str],
                                    *, out: np.ndarray | None = None
                                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """:func:`from_pose_signals`, and the local rotations it made on the way of
    those of ``joints`` that it converts as rotations (the log-map joints and
    the root's heading and tilt), unit quaternions [shape=(4, n_frames)] by
    joint name: the rotations the Euler angles written are of (to rounding,
    and up to the sign of q), for a caller that poses the output (forward
    kinematics) without converting those angles back."""
    y = np.asarray(signals, dtype=np.float64)
    kept: dict[str, np.ndarray] = {}
    if out is None:
        out = np.array(y, dtype=np.float64, copy=True)
    first = pose.first_frame
    step = _joints_per_chunk(y.shape[1])
    for b in pose.batches:
        b_rows, b_left, b_joints = b.rows, b.left, b.joints
        if b.moving is not None:  # the still joints: their input angles (_Batch)
            out[b.still_rows] = first[b.still_rows, None]
            b_rows, b_left, b_joints = b.rows[b.moving], b.left[b.moving], [b.joints[i] for i in b.moving]
        for lo in range(0, b_rows.shape[0], step):
            rows = b_rows[lo : lo + step]
            unit = np.empty((rows.shape[0], 4, y.shape[1]))  # joint first: one 4 × 4 product each
            rotvec = y[rows]  # (a copy: radians in place)
            rotvec *= _RAD_PER_DEG
            quat_exp(rotvec.transpose(1, 0, 2), out=unit.transpose(1, 0, 2))
            del rotvec
            quats = np.matmul(b_left[lo : lo + step], unit)  # (J, 4, n): M·exp(v)
            del unit
            for jr, q in zip(b_joints[lo : lo + step], quats):
                if jr.joint in joints:
                    kept[jr.joint] = q.copy()  # (not a view: the chunk is let go)
            primary = euler_from_quat(b.order, quats.transpose(1, 0, 2))
            del quats
            out[rows] = _continuous_euler(primary, first[rows].T).transpose(1, 0, 2)
            del primary
    root = pose.root
    if root is not None:
        px, _, pz = root.pos_rows
        step_x, step_z, quats = _root_path(y, pose)
        if quats is not None:
            rows = np.array(root.rot.rows, dtype=np.intp)  # type: ignore[union-attr]
            euler = _continuous_euler(euler_from_quat(root.rot.order, quats[:, None]),  # type: ignore[union-attr]
                                      first[rows][:, None])
            out[rows] = euler[:, 0]
            if root.joint in joints:
                kept[root.joint] = quats
        if px >= 0:
            out[px] = _integrate(root.start_xz[0], step_x)
        if pz >= 0:
            out[pz] = _integrate(root.start_xz[1], step_z)
    return out, kept


def _root_path(y: np.ndarray, pose: PoseSignals, *, rotations: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """World steps (x, z) per frame and the root's quaternions (None without a
    heading, or when ``rotations`` is false: the path alone) from the signals."""
    root = pose.root
    assert root is not None
    px, _, pz = root.pos_rows
    zero = np.zeros(y.shape[1])
    side = y[px] / pose.fps if px >= 0 else zero
    fwd = y[pz] / pose.fps if pz >= 0 else zero
    if root.rot is None:
        return side, fwd, None
    turn = np.radians(y[root.rot_row("Y")]) / pose.fps
    h = _integrate(root.start_heading, turn)
    mid = h + 0.5 * turn
    c, s = np.cos(mid), np.sin(mid)
    if not rotations:
        return c * side + s * fwd, -s * side + c * fwd, None
    tilt = quat_exp(np.radians(np.stack([y[root.rot_row("X")], zero, y[root.rot_row("Z")]])))
    return c * side + s * fwd, -s * side + c * fwd, quat_mul(_yaw_quat(h), tilt)


def root_path_end(signals: np.ndarray, pose: PoseSignals) -> tuple[float, float]:
    """The root's world (x, z) one frame after the last of ``signals``: the first
    frame plus every step the rates give, the last one included (a loop's travel)."""
    assert pose.root is not None
    step_x, step_z, _ = _root_path(np.asarray(signals, dtype=np.float64), pose, rotations=False)
    return pose.root.start_xz[0] + float(step_x.sum()), pose.root.start_xz[1] + float(step_z.sum())


def next_pass_start(data: np.ndarray, channels: tuple[str, ...]) -> np.ndarray:
    """A loop's first two frames as the two after its last [shape=(n_channels, 2)]:
    where its last frame leads (``data`` [shape=(n_channels, n_frames)], n_frames ≥ 2,
    Euler degrees), for a curve through the seam.

    Every joint but the root is as on those frames: the pose repeats. The root
    (:func:`root_motion_joint`) travels and turns from pass to pass, so the next
    pass is the first two frames carried by a turn about +Y and a ground shift
    that put its first frame one step on from the last as the last step went
    (the heading's last step again, and the last ground step turned by it, as
    a walker on a circle steps): its height, its tilt and the shape of its path
    repeat, as the rest of the pose does. A root rotation of fewer than three
    channels (no heading to split off) continues its last step, and the ground
    step is not turned. Rotation rows are on the branch nearest their last step
    continued.
    """
    out = np.array(data[:, :2], dtype=np.float64, copy=True)
    root = root_motion_joint(data, channels)
    if root is None:
        return out
    ahead = data[:, -1:] + (data[:, -1:] - data[:, -2:-1]) * np.arange(1.0, 3.0)  # the last step on
    last_turn = turn = 0.0
    for jr in (jr for jr in joint_rotations(channels) if jr.joint == root):
        rows = list(jr.rows)
        if jr.axes_used != 3:
            out[rows] = ahead[rows]
            continue
        q = quat_from_euler(jr.order, data[rows][:, [0, -2, -1]])
        h = 2.0 * np.arctan2(q[1], q[3])  # the heading (twist about +Y, as _heading reads it)
        last_turn = float(np.angle(np.exp(1j * (h[2] - h[1]))))
        turn = float(h[2] + last_turn - h[0])
        moved = quat_mul(_yaw_quat(np.full(2, turn)), quat_from_euler(jr.order, out[rows]))
        out[rows] = closest_euler_branch(euler_from_quat(jr.order, moved).T, None, ahead[rows].T).T
    pos = {c.rpartition(".")[2]: i for i, c in enumerate(channels)
           if c.rpartition(".")[0] == root and c.endswith("position")}
    x, z = pos.get("Xposition"), pos.get("Zposition")
    if x is None and z is None:
        return out
    ground = np.zeros((2, 3))  # x, z of frames 0, 1 and of the last step
    for k, row in enumerate((x, z)):
        if row is not None:
            ground[k] = data[row, 0], data[row, 1], data[row, -1] - data[row, -2]
    step_x, step_z = _turned(last_turn, ground[0, 2], ground[1, 2])
    on_x, on_z = _turned(turn, ground[0, :2] - ground[0, 0], ground[1, :2] - ground[1, 0])
    if x is not None:
        out[x] = data[x, -1] + step_x + on_x
    if z is not None:
        out[z] = data[z, -1] + step_z + on_z
    return out


def _turned(angle: float, x: np.ndarray | float, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Ground vectors (x, z) turned by ``angle`` (radians) about +Y, as ``_yaw_quat`` turns them."""
    c, s = np.cos(angle), np.sin(angle)
    return c * np.asarray(x) + s * np.asarray(z), -s * np.asarray(x) + c * np.asarray(z)


# ---------------------------------------------------------------------------
# a loop's Euler channels, closed
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BranchChange:
    """Where :func:`loop_on_first_branch` moved a joint's Euler channels: from
    ``frame`` on they are another triple of the same rotations (the first
    frame's branch), ``pole_deg`` from gimbal lock there; ``step_deg`` the
    largest step left in its channels at ``frame``, and ``turn_deg`` the most
    a tool interpolating those channels turns the joint away from the rotation
    between the two frames (``seam_turn_deg``: the same, had the seam kept
    the jump)."""

    joint: str
    frame: int
    pole_deg: float
    step_deg: float
    turn_deg: float
    seam_turn_deg: float

    def words(self) -> str:
        return (f"{self.joint}: its Euler channels change branch at frame {self.frame}, {self.pole_deg:.2g}° "
                f"from gimbal lock, so that the loop's last frame is on its first frame's branch (the rotation "
                f"winds round the pole over the loop): a {self.step_deg:.0f}° step in the channel values that "
                f"turns the joint by at most {self.turn_deg:.2g}° where a tool interpolates them (at the seam: "
                f"{self.seam_turn_deg:.0f}°)")


def _branched(e: np.ndarray, flip: bool, turns: np.ndarray) -> np.ndarray:
    """Euler triples [shape=(3, n)] on another branch: ``(a+180f, f ? 180−b : b,
    c+180f) + turns`` (f = ``flip``), the same rotations; one frame's choice
    (:func:`motioncore.rotations.nearest_euler_branch`) applied to them all."""
    out = e + turns[:, None]
    if flip:
        out[0] += 180.0
        out[1] = 180.0 - e[1] + turns[1]
        out[2] += 180.0
    return out


def _lerp_turn(order: str, lo: np.ndarray, hi: np.ndarray, lo_ref: np.ndarray, hi_ref: np.ndarray
               ) -> np.ndarray:
    """The most (degrees, [shape=(n,)]) that interpolating the channels from
    ``lo`` to ``hi`` [shape=(3, n)] turns away from interpolating ``lo_ref`` →
    ``hi_ref`` (the same rotations on one branch), over a quarter, half and
    three quarters of each step."""
    worst = np.zeros(lo.shape[1])
    for s in (0.25, 0.5, 0.75):
        p = quat_from_euler(order, lo + s * (hi - lo))
        q = quat_from_euler(order, lo_ref + s * (hi_ref - lo_ref))
        dot = np.minimum(np.abs((p * q).sum(axis=0)), 1.0)
        np.maximum(worst, 2.0 * np.degrees(np.arccos(dot)), out=worst)
    return worst


def loop_on_first_branch(data: np.ndarray, channels: tuple[str, ...], *, skip: Collection[str] = ()
                         ) -> tuple[np.ndarray, tuple[BranchChange, ...]]:
    """A loop's Euler channels with each joint's last frame on its first frame's branch.

    The undo follows each joint's branch frame to frame; a loop whose rotation
    winds round the gimbal pole (a forearm near it, mixed from several cycles)
    ends a turn or more away from where it started in channel values, though
    the rotation closes: a tool that loops the curves (an Euler-key engine,
    Blender's Cycles modifier) spins it at every seam. The change of branch
    (the same rotations, other triples: no pose changes) is made where it
    harms least, the step whose channel-value interpolation turns the joint
    least, which is where the rotation passes nearest gimbal lock; not at all
    where even that harms more than the seam's jump.

    data : [shape=(n_channels, n_frames)], Euler degrees; ``skip``: joints
        left as they are (the root: its heading winds from pass to pass).
    Returns the data (a new array where a joint moved; ``data`` itself
    otherwise, never modified) and what moved, for the report.
    """
    n = data.shape[1]
    changes = []
    out = data
    for jr in joint_rotations(channels):
        if n < 3 or jr.axes_used != 3 or len(set(jr.order)) != 3 or jr.joint in skip:
            continue
        e = data[list(jr.rows)]
        alternate, near = nearest_euler_branch(e[:, -1:].T, e[:, :1].T)
        flip, turns = bool(alternate[0]), near[0]
        if not flip and not turns.any():
            continue
        moved = _branched(e, flip, turns)
        # Interpolating e[t-1] → moved[t] against e[t-1] → e[t], at every t ≥ 1.
        harm = _lerp_turn(jr.order, e[:, :-1], moved[:, 1:], e[:, :-1], e[:, 1:])
        seam = _lerp_turn(jr.order, e[:, -1:], e[:, :1], moved[:, -1:], e[:, :1])[0]
        t = int(np.argmin(harm)) + 1
        if harm[t - 1] >= seam:
            continue
        if out is data:
            out = np.array(data, dtype=np.float64, copy=True)
        out[list(jr.rows), t:] = moved[:, t:]
        pole = 90.0 - abs(float(out[jr.rows[1], t] + 90.0) % 180.0 - 90.0)
        step = float(np.abs(out[list(jr.rows), t] - out[list(jr.rows), t - 1]).max())
        changes.append(BranchChange(jr.joint, t, pole, step, float(harm[t - 1]), float(seam)))
    return out, tuple(changes)
