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
  for any joint that stays within 150° of its mean; a joint that does not
  keeps its unwrapped Euler angles);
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
rotations come back through scipy and are written in each joint's own Euler
order on the branch that follows the one before in time, starting on the
input's first frame (no 360° jumps). Round trip: ``from(to(x)) == x`` to
rounding (about 1e-12 relative).

Shapes: data (n_channels, n_frames), time last; degrees for rotation rows.

The quaternion arithmetic is plain NumPy (scalar-last ``(x, y, z, w)`` as
scipy writes it, checked against ``scipy.spatial.transform.Rotation`` in the
tests): scipy's ``from_euler`` costs about 2.5 µs per rotation, 18 ms per
joint of a 7200-frame clip, more than the whole retime of its rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import JointRotation, _euler_of, closest_euler_branch, joint_rotations

__all__ = ["PoseSignals", "RootMotion", "to_pose_signals", "from_pose_signals", "root_motion_joint",
           "root_path_end"]

# A joint whose rotation leaves its mean by more than this (degrees) keeps
# its unwrapped Euler angles: its log map would come near the ±180° wrap.
_MAX_LOG_DEG = 150.0


# ---------------------------------------------------------------------------
# quaternions, scalar-last (x, y, z, w), arrays of shape (n, 4)
# ---------------------------------------------------------------------------
def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p·q`` (rotation q first, then p), broadcasting."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_from_euler(order: str, degrees: np.ndarray) -> np.ndarray:
    """Intrinsic Euler ``order`` ("ZXY": R = Rz·Rx·Ry), angles (n, 3) in degrees."""
    half = np.radians(degrees) * 0.5
    out = None
    for k, axis in enumerate(order):
        q = np.zeros((half.shape[0], 4))
        q[:, "XYZ".index(axis)] = np.sin(half[:, k])
        q[:, 3] = np.cos(half[:, k])
        out = q if out is None else quat_mul(out, q)
    return out


def euler_from_quat(order: str, q: np.ndarray) -> np.ndarray:
    """Intrinsic Euler angles (n, 3), degrees, of unit quaternions, middle angle in
    [−90°, 90°] (scipy's primary triple for distinct axes)."""
    i, j, k = ("XYZ".index(a) for a in order)
    e = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    m = quat_matrix(q)
    b = np.arcsin(np.clip(e * m[:, i, k], -1.0, 1.0))
    a = np.arctan2(-e * m[:, j, k], m[:, k, k])
    c = np.arctan2(-e * m[:, i, j], m[:, i, i])
    # Gimbal lock (|b| = 90°): a and c turn about one axis; put it all in a.
    lock = np.abs(m[:, i, k]) > 1.0 - 1e-12
    if lock.any():
        a[lock] = np.arctan2(e * m[lock, k, j], m[lock, j, j])
        c[lock] = 0.0
    return np.degrees(np.stack([a, b, c], axis=1))


def quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3), radians, angle in [0, π] (the w ≥ 0 sign)."""
    q = np.where(q[:, 3:] < 0, -q, q)
    v = q[:, :3]
    norm = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(norm, q[:, 3])
    scale = np.where(norm > 1e-12, angle / np.where(norm > 1e-12, norm, 1.0), 2.0 / q[:, 3])
    return v * scale[:, None]


def quat_exp(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) of rotation vectors (n, 3), radians."""
    angle = np.linalg.norm(rotvec, axis=1)
    # sin(θ/2)/θ = ½·sinc(θ/2π), finite at θ = 0
    out = np.empty((rotvec.shape[0], 4))
    out[:, :3] = rotvec * (0.5 * np.sinc(angle / (2.0 * np.pi)))[:, None]
    out[:, 3] = np.cos(0.5 * angle)
    return out


def quat_mean(q: np.ndarray) -> np.ndarray:
    """Chordal L2 mean (``Rotation.mean``): the top eigenvector of Σ q qᵀ, w ≥ 0."""
    _, vecs = np.linalg.eigh(q.T @ q)
    mean = vecs[:, -1]
    return -mean if mean[3] < 0 else mean


def _yaw_quat(h: np.ndarray) -> np.ndarray:
    out = np.zeros((h.shape[0], 4))
    out[:, 1], out[:, 3] = np.sin(0.5 * h), np.cos(0.5 * h)
    return out


@dataclass(frozen=True)
class RootMotion:
    """Where the root's game-engine signals live and where they start.

    ``pos_rows`` (x, y, z) and ``rot`` (its JointRotation, or None when the
    root has no three rotation channels: the velocity is then in world axes,
    no heading) index the motion's rows. ``start_xz`` and ``start_heading``
    (radians) are the input's first frame, where integration starts.
    """

    joint: str
    pos_rows: tuple[int, int, int]  # x, y, z rows; −1 where the joint has no such channel
    rot: JointRotation | None
    start_xz: tuple[float, float]
    start_heading: float


@dataclass(frozen=True, eq=False)
class PoseSignals:
    """What :func:`from_pose_signals` needs to undo :func:`to_pose_signals`.

    ``logmap`` joints (rows hold degrees of rotation vector about ``means[k]``,
    scalar-last quaternions), ``euler_rows`` (unwrapped Euler rows), ``root``
    and ``first_frame`` (the input's first frame, where Euler continuity starts).
    """

    channels: tuple[str, ...]
    fps: float
    logmap: tuple[JointRotation, ...]
    means: np.ndarray  # (n_logmap, 4)
    euler_rows: np.ndarray
    root: RootMotion | None
    first_frame: np.ndarray  # (n_channels,)

    @property
    def rate_rows(self) -> np.ndarray:
        """Rows that hold a rate (velocity, turning): a cadence-changing method
        scales them by the time-scale factor to keep the path's length."""
        if self.root is None:
            return np.zeros(0, dtype=np.intp)
        rows = [r for r in (self.root.pos_rows[0], self.root.pos_rows[2]) if r >= 0]
        if self.root.rot is not None:
            rows.append(self.root.rot.rows[self.root.rot.order.index("Y")])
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


def _heading(q: np.ndarray) -> np.ndarray:
    """Heading h (radians, unwrapped) with ``q = Ryaw(h)·T``, T without yaw:
    the twist about world +Y of each quaternion, ``2·atan2(q_y, q_w)``."""
    return np.unwrap(2.0 * np.arctan2(q[:, 1], q[:, 3]))


def _joint_quats(data: np.ndarray, jr: JointRotation) -> np.ndarray:
    return quat_from_euler(jr.order, _euler_of(data, jr))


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


def _integrate(start: float | np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_steps`: ``start`` then the running sum of the steps."""
    out = np.empty_like(steps)
    out[..., :1] = start if np.ndim(start) == 0 else np.asarray(start)[..., None]
    np.cumsum(steps[..., :-1], axis=-1, out=out[..., 1:])
    out[..., 1:] += out[..., :1]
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
    h0 = float(_heading(_joint_quats(data[:, :1], rot))[0]) if rot is not None else 0.0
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
    logmap, means, euler_rows = [], [], []
    for jr in joints.values():
        rows = list(jr.rows)
        if root is not None and root.rot is jr:
            continue
        if jr.axes_used != 3 or n < 2:
            euler_rows.extend(rows)
            continue
        quats = _joint_quats(data, jr)
        mean = quat_mean(quats)
        rv = np.degrees(quat_log(quat_mul(quat_conj(mean), quats)))
        if np.linalg.norm(rv, axis=1).max() > _MAX_LOG_DEG:
            euler_rows.extend(rows)
            continue
        x[rows] = rv.T
        logmap.append(jr)
        means.append(mean)
    if euler_rows:
        x[euler_rows] = np.unwrap(x[euler_rows], period=360.0, axis=-1)
    if root is not None:
        px, py, pz = root.pos_rows
        zero = np.zeros(n)
        step_x = _steps(data[px]) if px >= 0 else zero
        step_z = _steps(data[pz]) if pz >= 0 else zero
        if root.rot is not None:
            quats = _joint_quats(data, root.rot)
            h = _heading(quats)
            turn = _steps(h)
            tilt = quat_log(quat_mul(_yaw_quat(-h), quats))
            mid = h + 0.5 * turn
            c, s = np.cos(mid), np.sin(mid)
            # world step → heading frame: rotate by −h about +Y
            side, fwd = c * step_x - s * step_z, s * step_x + c * step_z
            r = {a: root.rot.rows[root.rot.order.index(a)] for a in "XYZ"}
            x[r["X"]] = np.degrees(tilt[:, 0])
            x[r["Y"]] = np.degrees(turn) * fps
            x[r["Z"]] = np.degrees(tilt[:, 2])
        else:
            side, fwd = step_x, step_z
        if px >= 0:
            x[px] = side * fps
        if pz >= 0:
            x[pz] = fwd * fps
    means_arr = np.array(means, dtype=np.float64).reshape(-1, 4)
    means_arr.setflags(write=False)
    first = np.array(data[:, 0], dtype=np.float64, copy=True)
    first.setflags(write=False)
    return x, PoseSignals(channels=tuple(channels), fps=float(fps), logmap=tuple(logmap),
                          means=means_arr, euler_rows=np.array(sorted(euler_rows), dtype=np.intp),
                          root=root, first_frame=first)


def from_pose_signals(signals: np.ndarray, pose: PoseSignals) -> np.ndarray:
    """Euler/position data [shape=(n_channels, n_frames)] back from signals of any length.

    ``signals`` is not modified. Rates are integrated at ``pose.fps``.
    """
    y = np.asarray(signals, dtype=np.float64)
    out = np.array(y, dtype=np.float64, copy=True)
    fps = pose.fps
    for k, jr in enumerate(pose.logmap):
        quats = quat_mul(pose.means[k], quat_exp(np.radians(y[list(jr.rows)].T)))
        _write_euler(out, quats, jr, pose.first_frame)
    root = pose.root
    if root is not None:
        px, py, pz = root.pos_rows
        zero = np.zeros(y.shape[1])
        side = y[px] / fps if px >= 0 else zero
        fwd = y[pz] / fps if pz >= 0 else zero
        if root.rot is not None:
            r = {a: root.rot.rows[root.rot.order.index(a)] for a in "XYZ"}
            turn = np.radians(y[r["Y"]]) / fps
            h = _integrate(root.start_heading, turn)
            tilt = quat_exp(np.radians(np.stack(
                [y[r["X"]], np.zeros(y.shape[1]), y[r["Z"]]], axis=1)))
            _write_euler(out, quat_mul(_yaw_quat(h), tilt), root.rot, pose.first_frame)
            mid = h + 0.5 * turn
            c, s = np.cos(mid), np.sin(mid)
            step_x, step_z = c * side + s * fwd, -s * side + c * fwd
        else:
            step_x, step_z = side, fwd
        if px >= 0:
            out[px] = _integrate(root.start_xz[0], step_x)
        if pz >= 0:
            out[pz] = _integrate(root.start_xz[1], step_z)
    return out


def root_path_end(signals: np.ndarray, pose: PoseSignals) -> tuple[float, float]:
    """The root's world (x, z) one frame after the last of ``signals``: the first
    frame plus every step the rates give, the last one included (a loop's travel)."""
    root = pose.root
    assert root is not None
    y = np.asarray(signals, dtype=np.float64)
    px, _, pz = root.pos_rows
    zero = np.zeros(y.shape[1])
    side = y[px] / pose.fps if px >= 0 else zero
    fwd = y[pz] / pose.fps if pz >= 0 else zero
    if root.rot is not None:
        turn = np.radians(y[root.rot.rows[root.rot.order.index("Y")]]) / pose.fps
        mid = _integrate(root.start_heading, turn) + 0.5 * turn
        c, s = np.cos(mid), np.sin(mid)
        side, fwd = c * side + s * fwd, -s * side + c * fwd
    return root.start_xz[0] + float(side.sum()), root.start_xz[1] + float(fwd.sum())


def _write_euler(out: np.ndarray, quats: np.ndarray, jr: JointRotation, first: np.ndarray) -> None:
    start = _euler_of(first[:, None], jr)[0]
    euler = closest_euler_branch(euler_from_quat(jr.order, quats), start, None)
    out[list(jr.rows)] = euler[:, : jr.axes_used].T
