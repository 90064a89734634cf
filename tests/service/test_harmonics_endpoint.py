"""POST /v1/harmonics decomposes the pose signals retime and the filters process
(issue 12), and says what each row holds; ``signals="channels"`` keeps the old view."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore.filters import decompose_pose_signals
from motioncore.harmonics import decompose_harmonics


def test_harmonics_decomposes_the_pose_signals_by_default(client, walk, walk_json):
    channels = ["Hips.Zposition", "Hips.Yrotation", "LeftUpLeg.Xrotation"]
    r = client.post("/v1/harmonics", json={"motion": walk_json, "channels": channels, "n_partials": 3,
                                           "max_frames": None})
    assert r.status_code == 200, r.text[:500]
    out = r.json()
    assert out["signals"] == "pose"
    # each row named for what it holds (the motion channel asked for: the row about its axis)
    assert out["channels"] == ["Hips.forward_velocity", "Hips.turning_rate", "LeftUpLeg.logmap_x"]
    assert out["signal_units"] == ["units/s forward (heading frame)", "deg/s, turning rate (about +Y)",
                                   "deg, log map about the mean, x component"]
    d, units = decompose_pose_signals(walk, channels=channels, n_partials=3)
    assert list(units) == out["signal_units"]
    np.testing.assert_allclose(np.array(out["amplitudes"]), d.amplitudes, atol=1e-9)
    # not the Euler channels' decomposition: the root's forward row is a velocity
    euler = decompose_harmonics(walk, channels=channels, n_partials=3)
    assert np.abs(np.array(out["amplitudes"]) - euler.amplitudes).max() > 1e-3


def test_harmonics_rows_hold_what_they_are_named(client, walk_json):
    """The walk's LeftLeg swings 40° about X only (channels Z, X, Y): its
    logmap_x row holds the swing, logmap_y and logmap_z hold nothing."""
    channels = ["LeftLeg.Zrotation", "LeftLeg.Xrotation", "LeftLeg.Yrotation"]
    r = client.post("/v1/harmonics", json={"motion": walk_json, "channels": channels, "n_partials": 2,
                                           "include_series": True, "max_frames": None})
    assert r.status_code == 200, r.text[:500]
    out = r.json()
    assert out["channels"] == ["LeftLeg.logmap_z", "LeftLeg.logmap_x", "LeftLeg.logmap_y"]
    a1 = np.array(out["amplitudes"])[:, 0].mean(axis=-1)
    assert a1[1] == pytest.approx(40.0, rel=0.05)
    assert a1[0] < 1e-6 and a1[2] < 1e-6


def test_harmonics_of_the_channels_as_they_are(client, walk, walk_json):
    r = client.post("/v1/harmonics", json={"motion": walk_json, "signals": "channels", "n_partials": 3,
                                           "channels": ["LeftUpLeg.Xrotation"], "max_frames": None})
    assert r.status_code == 200, r.text[:500]
    out = r.json()
    assert out["signals"] == "channels" and out["signal_units"] == ["deg, Euler (unwrapped)"]
    d = decompose_harmonics(walk, channels=["LeftUpLeg.Xrotation"], n_partials=3)
    np.testing.assert_allclose(np.array(out["amplitudes"]), d.amplitudes, atol=1e-9)


def test_filter_report_says_the_pose_signals_were_filtered(client, walk_json):
    r = client.post("/v1/filter", json={"motion": walk_json, "filter": "texture_gain", "gain": 0.5})
    assert r.status_code == 200, r.text[:500]
    assert r.json()["report"]["signals"] == "pose"
