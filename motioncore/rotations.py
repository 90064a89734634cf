"""Euler channels as smooth signals, and back.

BVH stores each joint's rotation as Euler angles in degrees, in the order its
CHANNELS line lists them: ``Zrotation Xrotation Yrotation`` means
``R = Rz(z) · Rx(x) · Ry(y)`` acting on column vectors, i.e. the *intrinsic*
sequence ``"ZXY"`` of ``scipy.spatial.transform.Rotation.from_euler`` (upper
case = intrinsic). Euler signals jump by 360° when an angle wraps and can
flip branch near gimbal lock; signal processing (cycles, LCT, harmonics,
retiming) wants smooth paths, so this module offers three continuous forms:

- :func:`unwrap_rotations` / :func:`wrap_rotations`: remove/restore the ±180°
  wrapping of each rotation channel (``np.unwrap`` with period 360°);
- :func:`euler_to_quaternions` / :func:`quaternions_to_euler`: unit
  quaternions, scalar-last ``(x, y, z, w)`` as scipy writes them, with
  hemisphere continuity (``q`` and ``-q`` are one rotation; consecutive
  frames are kept on the same side, so every component is continuous);
- :func:`to_expmap` / :func:`from_expmap`: the exponential map (rotation
  vector, radians) of each joint's rotation *relative to its mean rotation*,
  three smooth real signals per joint that any linear operation may process.

Going back to Euler angles picks, frame by frame, whichever of the two Euler
triples of a rotation (``(a, b, c)`` and ``(a+180, 180-b, c+180)``) and which
multiple of 360° lies closest to the previous frame (or to a reference), so
the written channels stay continuous too.

All rotation maths is ``scipy.spatial.transform.Rotation``; nothing here is
hand-written rotation algebra.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import MotionValidationError
from .motion import ROTATION_CHANNELS, Motion

__all__ = [
    "is_rotation_channel",
    "rotation_rows",
    "unwrap_rotations",
    "wrap_rotations",
    "JointRotation",
    "joint_rotations",
    "euler_to_quaternions",
    "quaternions_to_euler",
    "ExpmapBasis",
    "to_expmap",
    "from_expmap",
]


def is_rotation_channel(name: str) -> bool:
    """True for ``"<Joint>.Xrotation"`` and the like (any name ending in "rotation")."""
    return name.endswith("rotation")


def rotation_rows(channels: Sequence[str]) -> np.ndarray:
    """Indices of the rotation channels among ``channels``, as a read-only array.

    The rows depend on the names only, so they are found once per distinct
    tuple of names and shared: :func:`motioncore.retime` asks on every call,
    and testing 96 names cost more than the unwrap they select for. Read-only
    because every caller gets the same array (copy it to change it).
    """
    return _rotation_rows_of(tuple(channels))


@lru_cache(maxsize=256)
def _rotation_rows_of(channels: tuple[str, ...]) -> np.ndarray:
    rows = np.array([i for i, c in enumerate(channels) if is_rotation_channel(c)], dtype=np.intp)
    rows.setflags(write=False)
    return rows


def _checked(data: object, channels: Sequence[str]) -> np.ndarray:
    array = np.asarray(data, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] != len(channels):
        raise MotionValidationError(
            f"data must have shape (n_channels={len(channels)}, n_frames); got {array.shape}",
            field="data",
        )
    return array


def unwrap_rotations(data: object, channels: Sequence[str]) -> np.ndarray:
    """Remove 360° jumps from every rotation channel.

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)], degrees for rotations
    channels : sequence of str [len=n_channels]; rows whose name ends in
        ``"rotation"`` are unwrapped (``np.unwrap(period=360)`` along time),
        the others are returned unchanged.

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)], a new array.
    """
    array = _checked(data, channels)
    out = np.array(array, dtype=np.float64, copy=True)
    rows = rotation_rows(channels)
    if rows.size and out.shape[1] > 1:
        out[rows] = np.unwrap(out[rows], period=360.0, axis=-1)
    return out


def wrap_rotations(data: object, channels: Sequence[str]) -> np.ndarray:
    """Bring every rotation channel into (-180, 180] degrees; others unchanged.

    Returns a new array [shape=(n_channels, n_frames)].
    """
    array = _checked(data, channels)
    out = np.array(array, dtype=np.float64, copy=True)
    rows = rotation_rows(channels)
    if rows.size:
        x = out[rows]
        # x - 360·ceil((x-180)/360) lies in (-180, 180]: 180 stays 180, -180 → 180.
        out[rows] = x - 360.0 * np.ceil((x - 180.0) / 360.0)
    return out


@dataclass(frozen=True)
class JointRotation:
    """Where one joint's Euler angles live in a motion.

    ``rows`` are the data rows of its rotation channels in file order and
    ``order`` the matching intrinsic scipy sequence (``"ZXY"``). A joint with
    one or two rotation channels gets the missing axes appended at angle 0
    (``axes_used`` of them are real), so every joint has a 3-axis sequence.
    """

    joint: str
    order: str
    rows: tuple[int, ...]

    @property
    def axes_used(self) -> int:
        return len(self.rows)


def joint_rotations(channels: Sequence[str]) -> list[JointRotation]:
    """The joints with rotation channels, in channel order.

    Joint names come from ``"<Joint>.<axis>rotation"`` (the last ``.`` splits,
    so ``mixamorig:Hips`` or names with dots before it are fine).
    """
    by_joint: dict[str, list[tuple[str, int]]] = {}
    order: list[str] = []
    for i, name in enumerate(channels):
        if not is_rotation_channel(name):
            continue
        joint, _, kind = name.rpartition(".")
        if kind not in ROTATION_CHANNELS:
            raise MotionValidationError(
                f"rotation channel {name!r} is not '<Joint>.<X|Y|Z>rotation'", field="channels"
            )
        if joint not in by_joint:
            by_joint[joint] = []
            order.append(joint)
        by_joint[joint].append((kind[0], i))
    out = []
    for joint in order:
        axes = "".join(a for a, _ in by_joint[joint])
        if len(set(axes)) != len(axes):
            raise MotionValidationError(f"joint {joint!r} repeats a rotation axis", field="channels")
        full = axes + "".join(a for a in "XYZ" if a not in axes)
        out.append(JointRotation(joint=joint, order=full, rows=tuple(i for _, i in by_joint[joint])))
    return out


def _euler_of(data: np.ndarray, jr: JointRotation) -> np.ndarray:
    """(n_frames, 3) Euler angles (degrees) in ``jr.order``, zeros for missing axes."""
    angles = np.zeros((data.shape[1], 3))
    angles[:, : jr.axes_used] = data[list(jr.rows)].T
    return angles


def _rotations(data: np.ndarray, jr: JointRotation) -> Rotation:
    return Rotation.from_euler(jr.order, _euler_of(data, jr), degrees=True)


def _continuous_quats(quats: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions lie in one hemisphere (dot ≥ 0)."""
    if quats.shape[0] > 1:
        dots = np.einsum("ij,ij->i", quats[1:], quats[:-1])
        flips = np.concatenate([[1.0], np.where(dots < 0, -1.0, 1.0)])
        quats = quats * np.cumprod(flips)[:, None]
    return quats


def _continuous_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vectors (n_frames, 3) made continuous along time.

    ``θ·u`` and ``(θ + 2πk)·u`` (and ``(-θ)·(-u)``) are one rotation; scipy
    returns ``θ ∈ [0, π]``, which jumps by 2π when a joint turns more than
    180° from its mean (a root walking in circles). Orient the axes
    consistently (sign parity of consecutive dot products, as for
    quaternions) and unwrap the signed angle with period 2π.
    """
    if rotvec.shape[0] < 2:
        return rotvec
    angle = np.linalg.norm(rotvec, axis=1)
    axis = np.zeros_like(rotvec)
    nonzero = angle > 0
    axis[nonzero] = rotvec[nonzero] / angle[nonzero, None]
    dots = np.einsum("ij,ij->i", axis[1:], axis[:-1])
    signs = np.cumprod(np.concatenate([[1.0], np.where(dots < 0, -1.0, 1.0)]))
    angle = np.unwrap(angle * signs, period=2.0 * np.pi)
    return (angle * signs)[:, None] * axis


def euler_to_quaternions(motion: Motion) -> dict[str, np.ndarray]:
    """Each joint's rotation as unit quaternions with hemisphere continuity.

    Returns
    -------
    dict joint name -> np.ndarray [shape=(n_frames, 4)], scalar-last
    ``(x, y, z, w)``; the first frame has ``w ≥ 0`` and every later frame
    lies in the hemisphere of the one before. Joints without rotation
    channels are absent.
    """
    out: dict[str, np.ndarray] = {}
    for jr in joint_rotations(motion.channels):
        quats = _rotations(motion.data, jr).as_quat()
        if quats[0, 3] < 0:
            quats = -quats
        out[jr.joint] = _continuous_quats(quats)
    return out


def _closest_euler(
    rotations: Rotation, order: str, start: np.ndarray | None, reference: np.ndarray | None
) -> np.ndarray:
    """(n_frames, 3) Euler angles, continuous in time.

    Each rotation has two Euler triples (``(a, b, c)`` and ``(a+180, 180-b,
    c+180)`` for these distinct-axis orders) and any multiple of 360° on each
    angle. With a ``reference`` (n_frames, 3) each frame takes the candidate
    closest to it; otherwise each frame follows the one before, the first one
    following ``start`` when given.
    """
    primary = rotations.as_euler(order, degrees=True)
    if primary.ndim == 1:
        primary = primary[None, :]
    return closest_euler_branch(primary, start, reference)


def closest_euler_branch(
    primary: np.ndarray, start: np.ndarray | None, reference: np.ndarray | None
) -> np.ndarray:
    """:func:`_closest_euler` from the primary Euler triples (n_frames, 3), degrees,
    of any 3-distinct-axis order (for a caller that computed them itself)."""
    if reference is not None:
        use_alternate, turns = nearest_euler_branch(primary, reference)
        return np.where(use_alternate[:, None], _alternate(primary), primary) + turns
    alternate = _alternate(primary)
    # Without a reference, follow time. The branch (primary or alternate)
    # switches between t-1 and t exactly when the crossed pair is closer
    # than the same-branch pair (the two distances are symmetric), so the
    # branch is a running parity of switches: vectorised, no frame loop.
    if primary.shape[0] > 1:
        same = _turn_distance(primary[1:], primary[:-1])
        cross = _turn_distance(primary[1:], alternate[:-1])
        branch = np.concatenate([[0], np.cumsum(cross < same) % 2])
    else:
        branch = np.zeros(1, dtype=int)
    if start is not None and _turn_distance(alternate[:1], start[None])[0] < _turn_distance(primary[:1], start[None])[0]:
        branch = 1 - branch
    chosen = np.where(branch[:, None] == 1, alternate, primary)
    if chosen.shape[0] > 1:
        chosen = np.unwrap(chosen, period=360.0, axis=0)
    if start is not None:
        chosen = chosen + 360.0 * np.round((start - chosen[0]) / 360.0)
    return chosen


def _alternate(primary: np.ndarray) -> np.ndarray:
    """The other Euler triples (n_frames, 3) of the same rotations: ``(a+180, 180-b, c+180)``."""
    alternate = primary + np.array([180.0, 0.0, 180.0])
    alternate[:, 1] = 180.0 - primary[:, 1]
    return alternate


def nearest_euler_branch(primary: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which triple and turns put each of ``primary`` (n_frames, 3), degrees, nearest
    ``reference`` (n_frames, 3): ``(use_alternate [shape=(n_frames,)], turns
    [shape=(n_frames, 3)])``, so that the triple closest to the reference (the
    least sum of absolute differences; the primary one on a tie) is ``(alternate
    if use_alternate else primary) + turns``, turns whole multiples of 360°.
    :func:`closest_euler_branch`'s choice with a reference, for a caller that
    applies one frame's choice to other frames (a loop's last frame brought onto
    its first frame's branch, and every frame after the change with it)."""
    alternate = _alternate(primary)
    turns_p = 360.0 * np.round((reference - primary) / 360.0)
    turns_a = 360.0 * np.round((reference - alternate) / 360.0)
    use_alternate = (np.abs(alternate + turns_a - reference).sum(axis=1)
                     < np.abs(primary + turns_p - reference).sum(axis=1))
    return use_alternate, np.where(use_alternate[:, None], turns_a, turns_p)


def _turn_distance(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sum over the three angles of |u - v| taken modulo 360° into [0, 180]."""
    d = np.abs(np.remainder(u - v + 180.0, 360.0) - 180.0)
    return d.sum(axis=-1)


def quaternions_to_euler(
    quaternions: Mapping[str, object],
    motion: Motion,
    *,
    data: object | None = None,
    reference: object | None = None,
) -> np.ndarray:
    """Euler data back from :func:`euler_to_quaternions`-style quaternions.

    Parameters
    ----------
    quaternions : dict joint -> array_like [shape=(n_frames, 4)], scalar-last
        (any sign, need not be normalised). Every joint with rotation
        channels in ``motion`` must be present.
    motion : Motion
        Gives the channel layout and each joint's Euler order.
    data : array_like [shape=(n_channels, n_frames)], optional
        Source of the non-rotation rows (positions); default ``motion.data``
        when ``n_frames`` matches, else zeros.
    reference : array_like [shape=(n_channels, n_frames)], optional
        Euler data to stay closest to, frame by frame (e.g. the original
        motion, to round-trip exactly). Without it the angles are made
        continuous along time, starting near ``motion.data[:, 0]``.

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)], degrees for rotation rows.
    """
    joints = joint_rotations(motion.channels)
    n_frames = None
    for jr in joints:
        if jr.joint not in quaternions:
            raise MotionValidationError(f"no quaternions for joint {jr.joint!r}", field="quaternions")
        q = np.asarray(quaternions[jr.joint], dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 4 or (n_frames is not None and q.shape[0] != n_frames):
            raise MotionValidationError(
                f"quaternions[{jr.joint!r}] must have shape (n_frames, 4) like the others; got {q.shape}",
                field="quaternions",
            )
        n_frames = q.shape[0]
    if n_frames is None:
        n_frames = motion.n_frames
    out = _base(motion, data, n_frames)
    ref = None if reference is None else _checked(reference, motion.channels)
    if ref is not None and ref.shape[1] != n_frames:
        raise MotionValidationError(
            f"reference has {ref.shape[1]} frames, the quaternions {n_frames}", field="reference"
        )
    for jr in joints:
        rot = Rotation.from_quat(np.asarray(quaternions[jr.joint], dtype=np.float64))
        _store(out, rot, jr, motion, ref)
    return out


def _base(motion: Motion, data: object | None, n_frames: int) -> np.ndarray:
    if data is not None:
        base = _checked(data, motion.channels)
        if base.shape[1] != n_frames:
            raise MotionValidationError(
                f"data has {base.shape[1]} frames, the rotations {n_frames}", field="data"
            )
        return np.array(base, dtype=np.float64, copy=True)
    if motion.n_frames == n_frames:
        return np.array(motion.data, dtype=np.float64, copy=True)
    return np.zeros((motion.n_channels, n_frames))


def _store(
    out: np.ndarray, rot: Rotation, jr: JointRotation, motion: Motion, ref: np.ndarray | None
) -> None:
    if ref is not None:
        euler = _closest_euler(rot, jr.order, None, _euler_of(ref, jr))
    else:
        start = _euler_of(motion.data[:, :1], jr)[0]
        euler = _closest_euler(rot, jr.order, start, None)
    out[list(jr.rows)] = euler[:, : jr.axes_used].T


@dataclass(frozen=True)
class ExpmapBasis:
    """What :func:`from_expmap` needs to turn expmap signals back into Euler data.

    ``joints[k]`` owns signal rows ``3k, 3k+1, 3k+2`` (rotation vector x, y,
    z in radians, relative to ``mean_quats[k]``, scalar-last). ``channels``,
    ``first_frame`` (the motion's first frame, Euler continuity starts near
    it) and ``joints`` are taken from the motion that built the basis.
    """

    channels: tuple[str, ...]
    joints: tuple[JointRotation, ...]
    mean_quats: np.ndarray  # (n_joints, 4)
    first_frame: np.ndarray  # (n_channels,)

    @property
    def signal_names(self) -> tuple[str, ...]:
        return tuple(f"{jr.joint}.expmap_{a}" for jr in self.joints for a in "xyz")

    @property
    def rotation_rows(self) -> np.ndarray:
        return rotation_rows(self.channels)


def to_expmap(motion: Motion) -> tuple[np.ndarray, ExpmapBasis]:
    """Each joint's rotation as the exponential map about its mean rotation.

    For joint ``j`` with rotations ``R_j(t)`` and chordal mean ``M_j``
    (``Rotation.mean``), the signal is ``log(M_j⁻¹ · R_j(t))`` as a rotation
    vector in radians: smooth, and far from the ±π wrap of the log for any
    joint that stays within 180° of its mean.

    Returns
    -------
    signals : np.ndarray [shape=(n_joints * 3, n_frames)], radians
    basis : ExpmapBasis, for :func:`from_expmap`
    """
    joints = joint_rotations(motion.channels)
    signals = np.empty((3 * len(joints), motion.n_frames))
    means = np.empty((len(joints), 4))
    for k, jr in enumerate(joints):
        rot = _rotations(motion.data, jr)
        mean = rot.mean()
        means[k] = mean.as_quat()
        signals[3 * k : 3 * k + 3] = _continuous_rotvec((mean.inv() * rot).as_rotvec()).T
    means.setflags(write=False)
    first = np.array(motion.data[:, 0], copy=True)
    first.setflags(write=False)
    basis = ExpmapBasis(
        channels=motion.channels, joints=tuple(joints), mean_quats=means, first_frame=first
    )
    return signals, basis


def from_expmap(
    signals: object,
    basis: ExpmapBasis,
    *,
    data: object | None = None,
    reference: object | None = None,
) -> np.ndarray:
    """Euler data from expmap signals (inverse of :func:`to_expmap`).

    Parameters
    ----------
    signals : array_like [shape=(n_joints * 3, n_frames)], radians
    basis : ExpmapBasis from :func:`to_expmap`
    data : array_like [shape=(n_channels, n_frames)], optional
        Source of the non-rotation rows (e.g. retimed positions); zeros
        when omitted (the rotation rows are always computed).
    reference : array_like [shape=(n_channels, n_frames)], optional
        Euler data to stay closest to frame by frame; by default the angles
        are continuous in time starting near the basis motion's first frame.

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)], degrees for rotation rows.
    """
    sig = np.asarray(signals, dtype=np.float64)
    n_rows = 3 * len(basis.joints)
    if sig.ndim != 2 or sig.shape[0] != n_rows:
        raise MotionValidationError(
            f"expmap signals must have shape ({n_rows}, n_frames); got {sig.shape}", field="signals"
        )
    if not np.isfinite(sig).all():
        raise MotionValidationError("expmap signals hold non-finite values", field="signals")
    n_frames = sig.shape[1]
    if data is not None:
        out = np.array(_checked(data, basis.channels), dtype=np.float64, copy=True)
        if out.shape[1] != n_frames:
            raise MotionValidationError(
                f"data has {out.shape[1]} frames, the signals {n_frames}", field="data"
            )
    else:
        out = np.zeros((len(basis.channels), n_frames))
    ref = None if reference is None else _checked(reference, basis.channels)
    if ref is not None and ref.shape[1] != n_frames:
        raise MotionValidationError(
            f"reference has {ref.shape[1]} frames, the signals {n_frames}", field="reference"
        )
    for k, jr in enumerate(basis.joints):
        rot = Rotation.from_quat(basis.mean_quats[k]) * Rotation.from_rotvec(sig[3 * k : 3 * k + 3].T)
        if ref is not None:
            euler = _closest_euler(rot, jr.order, None, _euler_of(ref, jr))
        else:
            start = _euler_of(basis.first_frame[:, None], jr)[0]
            euler = _closest_euler(rot, jr.order, start, None)
        out[list(jr.rows)] = euler[:, : jr.axes_used].T
    return out
