"""Rotations: unwrap/wrap, quaternions and expmap round trips (scipy is the reference)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore import Joint, Motion, Skeleton
from motioncore.rotations import (
    euler_to_quaternions,
    from_expmap,
    joint_rotations,
    quaternions_to_euler,
    to_expmap,
    unwrap_rotations,
    wrap_rotations,
)


def _motion(angles: dict[str, np.ndarray], orders: dict[str, str], *, root_pos: np.ndarray | None = None) -> Motion:
    """One ROOT (optionally with positions) and a chain of joints with the given Euler orders."""
    joints = []
    rows = []
    names = list(angles)
    for k, name in enumerate(names):
        channels: tuple[str, ...] = tuple(f"{a}rotation" for a in orders[name])
        if k == 0 and root_pos is not None:
            channels = ("Xposition", "Yposition", "Zposition") + channels
            rows.extend(root_pos)
        rows.extend(angles[name])
        joints.append(Joint(name=name, parent=None if k == 0 else k - 1, offset=(0.0, 1.0, 0.0), channels=channels))
    skeleton = Skeleton(tuple(joints))
    return Motion(np.array(rows), skeleton.channel_names(), 1 / 30, skeleton=skeleton)


def test_unwrap_removes_360_jumps_only_on_rotation_channels():
    t = np.arange(200)
    true = 3.0 * t - 100.0  # a steady spin, degrees
    wrapped = (true + 180.0) % 360.0 - 180.0
    position = wrapped.copy()  # same numbers on a position channel must stay
    data = np.vstack([position, wrapped])
    out = unwrap_rotations(data, ["Hips.Xposition", "Hips.Yrotation"])
    np.testing.assert_allclose(out[1], true)
    np.testing.assert_array_equal(out[0], position)
    assert not np.shares_memory(out, data)
    np.testing.assert_array_equal(data[1], wrapped)  # input untouched


def test_wrap_is_into_half_open_interval_and_inverts_unwrap():
    x = np.array([[-540.0, -180.0, -179.9, 0.0, 180.0, 181.0, 540.0, 719.5]])
    w = wrap_rotations(x, ["J.Zrotation"])
    assert np.all(w > -180.0) and np.all(w <= 180.0)
    np.testing.assert_allclose(np.remainder(w - x, 360.0) % 360.0, 0.0, atol=1e-9)
    assert w[0, 1] == 180.0 and w[0, 0] == 180.0
    t = np.linspace(0, 10, 300)
    smooth = np.array([400 * np.sin(t)])
    np.testing.assert_allclose(unwrap_rotations(wrap_rotations(smooth, ["J.Xrotation"]), ["J.Xrotation"]), smooth - 0.0, atol=1e-9)


def test_bvh_order_is_intrinsic_sequence():
    z, x, y = 30.0, 20.0, 10.0
    m = _motion({"A": np.array([[z], [x], [y]])}, {"A": "ZXY"})
    q = euler_to_quaternions(m)["A"][0]
    expected = (
        Rotation.from_euler("z", z, degrees=True)
        * Rotation.from_euler("x", x, degrees=True)
        * Rotation.from_euler("y", y, degrees=True)
    )
    assert abs(abs(np.dot(q, expected.as_quat())) - 1) < 1e-12


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX", "YXZ", "XZY", "YZX"])
def test_quaternions_are_continuous_and_round_trip(order):
    rng = np.random.default_rng(1)
    n = 400
    t = np.arange(n) / 30
    angles = np.vstack([170 * np.sin(2 * np.pi * 0.3 * t + p) for p in rng.uniform(0, 6, 3)])
    angles[1] *= 0.4  # keep the middle angle off gimbal lock
    m = _motion({"A": angles}, {"A": order})
    q = euler_to_quaternions(m)["A"]
    assert q.shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0)  # one hemisphere frame to frame
    back = quaternions_to_euler({"A": -q}, m, reference=m.data)  # sign must not matter
    np.testing.assert_allclose(back, m.data, atol=1e-9)
    free = quaternions_to_euler({"A": q}, m)  # no reference: continuous in time
    np.testing.assert_allclose(free, unwrap_rotations(m.data, m.channels), atol=1e-9)


def test_euler_branch_flip_in_source_becomes_continuous():
    # (a, b, c) and (a+180, 180-b, c+180) are one rotation: a file may switch.
    n = 50
    a = np.linspace(10, 40, n)
    b = np.linspace(60, 80, n)
    c = np.linspace(-20, 20, n)
    flipped = np.vstack([a, b, c]).copy()
    flipped[:, 25:] = np.vstack([a[25:] + 180, 180 - b[25:], c[25:] + 180])
    m = _motion({"A": flipped}, {"A": "ZXY"})
    out = quaternions_to_euler(euler_to_quaternions(m), m)
    np.testing.assert_allclose(out, np.vstack([a, b, c]), atol=1e-9)


def test_expmap_round_trip_and_smooth_near_mean():
    n = 300
    t = np.arange(n) / 60
    ang = {
        "Root": np.vstack([40 * np.sin(2 * np.pi * t), 15 * np.cos(2 * np.pi * t), 175 + 10 * np.sin(4 * np.pi * t)]),
        "Knee": np.vstack([70 * np.sin(2 * np.pi * t) + 60, 5 * np.sin(2 * np.pi * t), np.zeros(n)]),
    }
    pos = np.vstack([100 * t, 90 + np.sin(2 * np.pi * t), np.zeros(n)])
    m = _motion(ang, {"Root": "ZXY", "Knee": "XYZ"}, root_pos=pos)
    signals, basis = to_expmap(m)
    assert signals.shape == (6, n)
    # about the mean: small, continuous, mean rotation vector ~ 0
    # no step is larger than the Euler steps allow (the geodesic step is at
    # most the sum of the three angle steps), so no 2π wraps
    rows = np.arange(3, 9)
    euler_step = np.abs(np.diff(np.radians(m.data[rows]), axis=1))
    step_bound = max(euler_step[:3].sum(axis=0).max(), euler_step[3:].sum(axis=0).max())
    assert np.linalg.norm(np.diff(signals, axis=1).reshape(2, 3, -1), axis=1).max() < 1.5 * step_bound
    back = from_expmap(signals, basis, data=m.data)
    np.testing.assert_allclose(back, unwrap_rotations(m.data, m.channels), atol=1e-8)
    np.testing.assert_array_equal(back[:3], pos)  # positions from data=
    zeros = from_expmap(signals, basis)
    np.testing.assert_array_equal(zeros[:3], 0.0)


def test_joint_with_fewer_rotation_axes():
    m = _motion({"A": np.vstack([np.linspace(-170, 170, 40)])}, {"A": "Z"})
    (jr,) = joint_rotations(m.channels)
    assert jr.order == "ZXY" and jr.axes_used == 1
    np.testing.assert_allclose(quaternions_to_euler(euler_to_quaternions(m), m), m.data, atol=1e-9)
    s, b = to_expmap(m)
    np.testing.assert_allclose(from_expmap(s, b), m.data, atol=1e-8)


def test_corpus_rotations_round_trip(corpus_dir):
    from motioncore import read_bvh

    m = read_bvh(corpus_dir / "odd_mixed_euler_orders_30fps.bvh")
    q = euler_to_quaternions(m)
    np.testing.assert_allclose(quaternions_to_euler(q, m, reference=m.data), m.data, atol=1e-9)
    s, b = to_expmap(m)
    np.testing.assert_allclose(from_expmap(s, b, reference=m.data, data=m.data), m.data, atol=1e-8)
