"""``frame_rate.method`` says what ran: copied input frames, or interpolation.

A 120 fps clip asked at 30 fps is every 4th input frame (nothing is
interpolated); the words used to name the cubic Hermite curve all the same.
"""

from __future__ import annotations

import numpy as np

from motioncore import Motion, motion_to_json
from tests.service.conftest import walk_motion


def _at_120_fps() -> Motion:
    walk = walk_motion(480, period_frames=120)
    return Motion(walk.data, walk.channels, 1.0 / 120, walk.skeleton)


def test_every_4th_frame_is_said_as_copied_and_is_the_input(client):
    motion = _at_120_fps()
    r = client.post("/v1/retime", json={"motion": motion_to_json(motion), "factor": 1, "fps": 30,
                                        "method": "resample"})
    assert r.status_code == 200, r.text[:300]
    answer = r.json()
    words = answer["frame_rate"]["method"]
    assert words.startswith("every output frame is an input frame (every 4th), copied: nothing interpolated"), words
    assert "Hermite" not in words and "spline" not in words
    out = np.array(answer["motion"]["data"])
    assert out.shape[1] == 120
    np.testing.assert_array_equal(out, motion.data[:, ::4])  # what the words say, exactly


def test_a_rate_between_frames_names_the_interpolation_and_what_was_copied(client):
    motion = _at_120_fps()
    r = client.post("/v1/retime", json={"motion": motion_to_json(motion), "factor": 1, "fps": 50,
                                        "method": "resample"})
    assert r.status_code == 200, r.text[:300]
    words = r.json()["frame_rate"]["method"]
    out = np.array(r.json()["motion"]["data"])
    # 120/50 = 2.4 input frames a step: every 5th output frame is an input frame (0, 12, 24, ...).
    copied = [j for j in range(out.shape[1]) if (j * 12) % 5 == 0]
    assert words.startswith("rotations: cubic Hermite on the rotation group per joint; other channels: "
                            f"cubic spline ({len(copied)} of {out.shape[1]} output frames are input frames, "
                            "copied)"), words
    np.testing.assert_array_equal(out[:, copied], motion.data[:, [j * 12 // 5 for j in copied]])
