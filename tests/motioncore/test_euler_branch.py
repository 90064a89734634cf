"""One rule for the Euler branch nearest a reference (rotations.nearest_euler_branch).

``closest_euler_branch`` with a reference and a loop's branch change
(``pose_signals.loop_on_first_branch``, which applies its last frame's choice
to every frame after the change) both read it: a triple, ``(a, b, c)`` or
``(a+180, 180−b, c+180)``, plus whole turns, the least summed distance from
the reference, the primary one on a tie.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

from motioncore.rotations import closest_euler_branch, nearest_euler_branch


def brute_force(primary: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The closest candidate by trying both triples and turns of −5…5 on each angle
    (the primary triple first, so that it keeps a tie)."""
    alternate = np.stack([primary[:, 0] + 180.0, 180.0 - primary[:, 1], primary[:, 2] + 180.0], axis=1)
    turns = 360.0 * np.array(list(itertools.product(range(-5, 6), repeat=3)), dtype=np.float64)
    candidates = np.concatenate([primary[:, None] + turns, alternate[:, None] + turns], axis=1)
    distance = np.abs(candidates - reference[:, None]).sum(axis=-1)
    return candidates[np.arange(primary.shape[0]), distance.argmin(axis=1)]


def test_the_choice_is_closest_euler_branchs_and_the_closest_candidate():
    rng = np.random.default_rng(7)
    primary = Rotation.random(200, random_state=11).as_euler("ZYX", degrees=True)
    reference = primary + rng.normal(0.0, 150.0, primary.shape) + 360.0 * rng.integers(-2, 3, primary.shape)
    use_alternate, turns = nearest_euler_branch(primary, reference)
    alternate = primary + np.array([180.0, 0.0, 180.0])
    alternate[:, 1] = 180.0 - primary[:, 1]
    chosen = np.where(use_alternate[:, None], alternate, primary) + turns
    np.testing.assert_array_equal(chosen, closest_euler_branch(primary, None, reference))
    np.testing.assert_allclose(chosen, brute_force(primary, reference), atol=1e-9)
    assert np.array_equal(turns, 360.0 * np.round(turns / 360.0))
    assert 0 < use_alternate.sum() < use_alternate.size  # both triples are taken somewhere
    same = Rotation.from_euler("ZYX", chosen, degrees=True) * Rotation.from_euler("ZYX", primary, degrees=True).inv()
    assert np.degrees(same.magnitude()).max() < 1e-6


def test_a_tie_keeps_the_primary_triple():
    primary = np.array([[0.0, 90.0, 0.0]])  # the alternate, (180, 90, 180), is as far from the reference
    use_alternate, turns = nearest_euler_branch(primary, np.array([[90.0, 90.0, 90.0]]))
    assert not use_alternate[0] and not turns.any()
    use_alternate, turns = nearest_euler_branch(primary, np.array([[170.0, 90.0, 530.0]]))
    assert use_alternate[0] and np.array_equal(turns[0], [0.0, 0.0, 360.0])
