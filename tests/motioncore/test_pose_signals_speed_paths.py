"""The faster spellings in the retime output path give the plain ones' answers:
the 4 × 4 left-multiplication matrices, the in-place integer unwrap, Euler
continuity batched over joints of every kind, the frames-first LCT dilation
whatever its channel chunks, sine and cosine from one tangent, arctan2 from
arctan, and degrees as a product."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore.pose_signals import (
    _DEG_PER_RAD,
    _RAD_PER_DEG,
    _atan2,
    _continuous_euler,
    _sin_cos,
    _unwrap_degrees,
    euler_from_quat,
    left_matrices,
    quat_mul,
)
from motioncore.rotations import closest_euler_branch

import motioncore  # noqa: F401  (motioncore.retime is shadowed by the function)

retime_module = sys.modules["motioncore.retime"]


def test_left_matrices_multiply_as_quat_mul() -> None:
    rng = np.random.default_rng(0)
    p = Rotation.random(5, random_state=1).as_quat().T  # (4, J)
    q = rng.standard_normal((5, 4, 300))  # (J, 4, n), joint first
    want = quat_mul(p[:, :, None], q.transpose(1, 0, 2))
    got = np.matmul(left_matrices(p), q).transpose(1, 0, 2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)


def test_unwrap_in_place_is_numpys_unwrap() -> None:
    rng = np.random.default_rng(2)
    angles = np.cumsum(rng.normal(0, 70, (3, 4, 500)), axis=-1)
    angles = angles - 360.0 * np.round(angles / 360.0)  # wrapped into [-180, 180]
    angles[0, 0, 100:] += 720.0  # a jump of two turns
    want = np.unwrap(angles, period=360.0, axis=-1)
    work = angles.copy()
    assert _unwrap_degrees(work) is work
    np.testing.assert_allclose(work, want, rtol=0, atol=1e-9)  # (np.unwrap sums in floats)
    assert np.array_equal(work[..., 0], angles[..., 0])


def _gimbal_walk(order: str, n: int, seed: int) -> np.ndarray:
    """Quaternions [shape=(4, n)] of a rotation wandering through gimbal lock and
    round the ±180° wrap of the outer angles."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    euler = np.stack([400.0 * t + 20 * np.sin(9 * t), 95.0 * np.sin(7 * t + seed),
                      -300.0 * t + rng.normal(0, 2, n)], axis=1)
    return Rotation.from_euler(order, euler, degrees=True).as_quat().T


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "YXZ"])
def test_batched_continuity_matches_the_one_joint_reference(order: str) -> None:
    # Joints of each kind in one batch: continuous already, wrapping only,
    # through gimbal lock, and starting on the alternate branch.
    n = 400
    calm = Rotation.from_euler(order, np.stack([10 * np.sin(np.linspace(0, 6, n)),
                                                np.zeros(n), np.full(n, 30.0)], axis=1),
                               degrees=True).as_quat().T
    wrapping = Rotation.from_euler(order, np.stack([np.linspace(0, 700, n), np.full(n, 20.0),
                                                    np.linspace(0, -500, n)], axis=1),
                                   degrees=True).as_quat().T
    quats = np.stack([calm, wrapping, _gimbal_walk(order, n, 0), _gimbal_walk(order, n, 1)], axis=1)
    primary = euler_from_quat(order, quats)  # (3, J, n)
    start = primary[:, :, 0] + np.array([[360.0], [0.0], [-720.0]])
    start[:, 3] = [primary[0, 3, 0] + 180.0, 180.0 - primary[1, 3, 0], primary[2, 3, 0] + 180.0]
    got = _continuous_euler(primary.copy(), start)
    for j in range(quats.shape[1]):
        want = closest_euler_branch(primary[:, j].T, start[:, j], None).T
        np.testing.assert_allclose(got[:, j], want, rtol=0, atol=1e-9)
    steps = np.abs(np.diff(got, axis=-1))
    assert steps.max() < 90.0  # continuous: no 360° or branch jump left


def _clip(n_channels: int = 12, n_frames: int = 900) -> np.ndarray:
    rng = np.random.default_rng(5)
    t = np.arange(n_frames)
    phase = rng.uniform(0, 2 * np.pi, (n_channels, 1))
    return 20 * np.sin(2 * np.pi * t / 61.3 + phase) + rng.normal(0, 0.3, (n_channels, n_frames))


@pytest.mark.parametrize("loop, n_out", [(False, 1500), (False, 500), (True, 1300)])
def test_the_dilation_does_not_depend_on_its_channel_chunks(monkeypatch, loop: bool, n_out: int) -> None:
    x = _clip()
    plan = retime_module._plan(x.shape[1], n_out, 61.3, loop=loop, nearest=not loop)
    assert plan is not None
    whole = retime_module._run_lct(x, plan)
    monkeypatch.setattr(retime_module, "_chunk_channels", lambda n_frames: 5)
    chunked = retime_module._run_lct(x, plan)
    np.testing.assert_array_equal(chunked, whole)
    assert whole.shape == (x.shape[0], n_out) and whole.flags.c_contiguous


def test_sine_and_cosine_from_one_tangent() -> None:
    # Half angles of unwrapped Euler channels (several turns), exact quarter and
    # half turns, where the tangent nears ±1 and its poles, and zeros of both signs.
    rng = np.random.default_rng(7)
    angle = np.concatenate([rng.uniform(-4 * np.pi, 4 * np.pi, 20_000),
                            np.arange(-8, 9) * (np.pi / 2), [0.0, -0.0, 1e-300, np.pi - 1e-9]])
    sin, cos = np.empty_like(angle), np.empty_like(angle)
    _sin_cos(angle, sin, cos)
    np.testing.assert_allclose(sin, np.sin(angle), rtol=0, atol=4e-16)
    np.testing.assert_allclose(cos, np.cos(angle), rtol=0, atol=4e-16)
    assert np.all(np.abs(sin * sin + cos * cos - 1.0) < 1e-15)
    assert np.array_equal(np.signbit(sin[angle == 0.0]), np.signbit(angle[angle == 0.0]))


def test_arctan2_from_arctan_in_every_quadrant_and_on_signed_zeros() -> None:
    rng = np.random.default_rng(8)
    y, x = rng.standard_normal((2, 20_000)) * rng.choice([1e-8, 1.0, 1e8], (2, 20_000))
    edge = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf])
    ey, ex = (a.ravel() for a in np.meshgrid(edge, edge))
    y, x = np.concatenate([y, ey, [np.nan, 1.0]]), np.concatenate([x, ex, [1.0, np.nan]])
    want = np.arctan2(y, x)
    got = _atan2(y, x)
    finite = np.isfinite(want)
    np.testing.assert_allclose(got[finite], want[finite], rtol=4e-16, atol=0)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.array_equal(np.signbit(got[finite]), np.signbit(want[finite]))  # (±0 and ±π by y's sign)
    out = np.empty_like(y)
    assert _atan2(y, x, out=out) is out


def test_degrees_as_a_product_are_numpys_degrees() -> None:
    angle = np.random.default_rng(9).standard_normal(10_000) * 1e3
    assert np.array_equal(angle * _DEG_PER_RAD, np.degrees(angle))
    assert np.array_equal(angle * _RAD_PER_DEG, np.radians(angle))


@pytest.mark.parametrize("rows", [slice(2, 7), np.array([0, 3, 4, 8, 9])])
def test_the_dilations_transposed_copy_is_a_plain_transpose(rows) -> None:
    part = np.random.default_rng(11).standard_normal((2 * retime_module._TRANSPOSE_FRAMES + 37, 5))
    want, got = np.zeros((10, part.shape[0])), np.zeros((10, part.shape[0]))
    want[rows] = part.T
    retime_module._copy_transposed(got, rows, part)
    assert np.array_equal(got, want)
