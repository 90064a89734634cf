"""The mechanisms that make the planted-feet stage cheap, where they could break.

A warm retime runs the stage on every request and a cold one also builds its
input side, so the stage batches its NumPy work: the chain's joints are posed
one tree depth at a time, both legs' IK runs side by side, the speed bound
tries its candidates at once and the input is posed once for two uses. Each
batch must give the very values (bits, not a tolerance) of the one-at-a-time
form it replaced: the service's answers are bit-identical with and without a
plan, and to earlier versions.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore import Joint, Motion, Skeleton, read_bvh
from motioncore import foot_contact as fc
from motioncore.kinematics import chain_pose, chain_positions, forward_kinematics

from tests.conftest import read_corpus_motion

_MIXED = ("mixed_orders_rotations_first.bvh", "channel_counts_leaf_without_end_site.bvh",
          "two_roots_end_site_case.bvh")


def _jittered(motion: Motion, seed: int = 0) -> np.ndarray:
    """The motion's channels plus a few degrees (units) of noise: every joint turns."""
    return motion.data + np.random.default_rng(seed).normal(scale=5.0, size=motion.data.shape)


@pytest.mark.parametrize("name", _MIXED)
def test_chain_pose_is_forward_kinematics_on_mixed_orders_axes_and_roots(fixtures_dir, name) -> None:
    motion = read_bvh(fixtures_dir / name)
    data = _jittered(motion)
    kin = forward_kinematics(motion, data, end_sites=False)
    points = list(range(len(motion.skeleton.joints)))[::-1]  # any order, every joint
    pos, rot = chain_pose(motion, points, data)
    np.testing.assert_allclose(pos, kin.positions[:, points], atol=1e-9)
    for i, k in enumerate(points):  # the same rotations (a quaternion's sign is free)
        want = forward_kinematics_rotation(motion, data, k)
        np.testing.assert_allclose(np.abs((rot[:, i].T * want).sum(axis=1)), 1.0, atol=1e-9)


def forward_kinematics_rotation(motion: Motion, data: np.ndarray, k: int) -> np.ndarray:
    """Joint k's world rotation as scipy composes it (x, y, z, w) [shape=(n, 4)]."""
    joints = motion.skeleton.joints
    chain = []
    while k is not None:
        chain.append(k)
        k = joints[k].parent
    world = Rotation.identity(data.shape[1])
    for j in reversed(chain):
        joint = joints[j]
        rows = [motion.channel_index(f"{joint.name}.{c}") for c in joint.channels
                if c.endswith("rotation")]
        if rows:
            world = world * Rotation.from_euler(joint.rotation_order.upper(), data[rows].T,
                                                degrees=True)
    return world.as_quat()


def test_a_joint_is_posed_to_the_same_bits_whatever_else_is_posed_and_on_any_frames() -> None:
    """analyse_feet poses the named feet's chains once, on every frame, and reads
    the ROOT, points and hips from it, and the feet search from its subsample."""
    motion = read_corpus_motion("cmu_12_01_walk")
    feet = [i for i, j in enumerate(motion.skeleton.joints) if "Foot" in j.name or "Toe" in j.name]
    everything = chain_positions(motion, list(range(len(motion.skeleton.joints))))
    alone = chain_positions(motion, feet)
    assert np.array_equal(everything[:, feet], alone)
    stride = 8
    assert np.array_equal(alone[::stride], chain_positions(motion, feet, motion.data[:, ::stride]))


def _bounded_one_at_a_time(correction, root_xz, free, fps, target_speed):
    """The speed bound as it was written before its candidates were batched."""
    base = fc._mean_speed(root_xz)
    if base <= 0 or target_speed <= 0:
        return correction
    allowed = max(fc.MAX_SPEED_CHANGE, abs(base / target_speed - 1.0))

    def change(c):
        return abs(fc._mean_speed(root_xz + c) / target_speed - 1.0)

    if change(correction) <= allowed:
        return correction
    window = max(1, int(round(fps)))
    slow = fc.uniform_filter1d(correction, window, axis=0, mode="nearest")
    share = free + fc.FREE_FLOOR
    share = share / fc.uniform_filter1d(share, window, mode="nearest")
    give = np.concatenate([np.zeros((1, 2)),
                           np.cumsum(np.diff(slow, axis=0) * share[:, None], axis=0)])
    for a in np.linspace(0.05, 1.0, 20):
        c = correction - a * give
        if change(c) <= allowed:
            return c
    for b in np.linspace(0.95, 0.0, 20):
        c = b * (correction - give)
        if change(c) <= allowed:
            return c
    return np.zeros_like(correction)


@pytest.mark.parametrize("seed", range(12))
def test_the_speed_bound_picks_what_one_candidate_at_a_time_picked(seed) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(9, 700))
    root_xz = np.cumsum(rng.normal(1.0, 0.3, size=(n, 2)), axis=0)
    # From a correction the bound leaves alone to one it must undo entirely: a
    # wiggle (given back by scaling all of it) or a slow drift (its slow part).
    if seed % 3:
        correction = np.cumsum(rng.normal(0.0, 0.05 + 0.3 * seed, size=(n, 2)), axis=0)
    else:
        drift = np.linspace(0.0, 1.0, n)[:, None] * rng.normal(0.0, 0.02 * n * (1 + seed), 2)
        correction = drift + rng.normal(0.0, 0.01, size=(n, 2))
    correction[0] = 0.0
    free = rng.uniform(0.0, 1.0, size=n - 1) * (seed % 2)
    target = fc._mean_speed(root_xz) * rng.uniform(0.9, 1.1)
    got = fc._bounded(correction, root_xz, free, 120.0, target)
    want = _bounded_one_at_a_time(correction, root_xz, free, 120.0, target)
    assert np.array_equal(got, want)


def _planted_share_per_point(positions: np.ndarray) -> float:
    shares = []
    for k in range(positions.shape[1]):
        p = positions[:, k]
        lo, hi = np.percentile(p[:, 1], [5, 95])
        low = p[:, 1] < lo + fc.LOW_SHARE[0] * (hi - lo)
        both = low[1:] & low[:-1]
        speed = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=1)
        if both.sum() > 5:
            shares.append(float(np.median(speed[both]) / max(np.percentile(speed, 95), 1e-12)))
    return float(np.median(shares)) if shares else float("inf")


def test_the_planted_share_of_all_points_at_once_is_the_per_point_one() -> None:
    rng = np.random.default_rng(3)
    for _ in range(40):
        n, k = int(rng.integers(8, 600)), int(rng.integers(1, 6))
        p = np.cumsum(rng.normal(size=(n, k, 3)), axis=0)
        p[:, :, 1] = np.abs(np.sin(np.arange(n)[:, None] * rng.uniform(0.02, 0.2, k)))
        assert fc._planted_share(p) == _planted_share_per_point(p)


@pytest.mark.parametrize("loop", [False, True])
def test_both_legs_held_at_once_are_each_leg_held_alone(monkeypatch, loop) -> None:
    """_pin_legs runs the two legs' IK side by side; one leg per call must write
    the same channels, bit for bit."""
    import dataclasses
    import importlib

    from motioncore.retime import retime

    rt = importlib.import_module("motioncore.retime")  # the module (the package's `retime` is the function)

    motion = read_corpus_motion("cmu_12_01_walk")
    calls = []
    real = fc._pin_legs

    def spy(motion_, y, out, legs, pose, **kw):
        calls.append((y.copy(), out.copy(), legs, pose, kw))
        return real(motion_, y, out, legs, pose, **kw)

    monkeypatch.setattr(fc, "_pin_legs", spy)
    # the IK must run to be compared: the loop's root correction alone leaves its feet
    # sliding less than the input's, so hold them to feet that do not slide at all
    monkeypatch.setattr(rt, "analyse_feet", lambda m: dataclasses.replace(
        fc.analyse_feet(m), planted_share=0.0))
    retime(motion, factor=1.7, loop=loop)
    (y, before, legs, pose, kw), = calls
    assert len(legs) == 2
    both = before.copy()
    moved_both = real(motion, y, both, legs, pose, **kw)
    one_by_one = before.copy()
    moved = [real(motion, y, one_by_one, [leg], pose, **kw) for leg in legs]
    assert moved_both[0] == sum(m[0] for m in moved) == 2
    assert moved_both[1] == max(m[1] for m in moved)
    assert np.array_equal(both, one_by_one)
    assert not np.array_equal(both, before)  # the IK did move the legs
