"""decompose_pose_signals names each row for what it holds (issue 12 pose
signals): a joint's log map component in the row of its channel about that
axis, the root's rows for the velocity, height, tilt and turning rate."""

from __future__ import annotations

import numpy as np

from motioncore.filters import decompose_pose_signals
from tests.conftest import read_corpus_motion


def test_knee_swing_is_in_the_row_named_for_it_on_a_real_walk():
    walk = read_corpus_motion("cmu_12_01_walk")
    d, units = decompose_pose_signals(walk, channels=["RightLeg.Xrotation", "RightLeg.Zrotation"], n_partials=2)
    assert d.channels == ("RightLeg.logmap_x", "RightLeg.logmap_z")
    assert units == ("deg, log map about the mean, x component", "deg, log map about the mean, z component")
    a1 = d.amplitudes[:, 0].mean(axis=-1)
    assert a1[0] > 10.0 > 1e-3 > a1[1]  # the knee swings about its X axis (about 19°)
    assert 0.6 < d.frequencies_hz[0, 0].mean() < 0.95


def test_root_rows_are_named_for_the_game_engine_signals():
    walk = read_corpus_motion("cmu_12_01_walk")
    d, units = decompose_pose_signals(walk, channels=[c for c in walk.channels if c.startswith("Hips.")],
                                      n_partials=1)
    assert set(d.channels) == {f"Hips.{s}" for s in ("sideways_velocity", "height", "forward_velocity",
                                                     "tilt_x", "tilt_z", "turning_rate")}
    fwd = d.channels.index("Hips.forward_velocity")
    assert units[fwd] == "units/s forward (heading frame)"
    # selected by the signal's own name or by the motion channel whose row holds it
    by_signal, _ = decompose_pose_signals(walk, channels=["Hips.forward_velocity"], n_partials=1)
    by_channel, _ = decompose_pose_signals(walk, channels=["Hips.Zposition"], n_partials=1)
    assert by_channel.channels == by_signal.channels == ("Hips.forward_velocity",)
    np.testing.assert_array_equal(by_signal.amplitudes, by_channel.amplitudes)
