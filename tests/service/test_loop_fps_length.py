"""A loop delivered at ``fps`` is the requested duration rounded once, at fps
(review item). A clip lasts ``n_frames / fps`` (``Motion.duration_s``, the
frame-rate change's count). Before, a factor's length was first rounded to
whole input frames and then again at fps, which could land a frame off: 481
frames at 120 fps × 2.5 is 10.021 s, 301 frames at 30 fps (10.033 s), where the
loop came out 300 (10.0 s); a 10.011 s loop at 50 fps came out 500, not 501.
At factor 1 the 481-frame clip's loop at 30 fps is 120 frames (4.0 s against
its 4.008 s; 121 would be 4.033 s): right, made of 480 input frames so that
every output frame is one of the loop's own."""

from __future__ import annotations

import pytest

from motioncore import motion_from_json, motion_to_json
from tests.service.test_loop_fps import capture_120fps


@pytest.mark.parametrize(("request_length", "fps", "n_out"), [
    ({"factor": 2.5}, 30.0, 301),  # 10.0208 s × 30 = 300.6
    ({"duration_s": 10.011}, 50.0, 501),  # × 50 = 500.55 (50 fps does not divide 120)
    ({"factor": 1.0}, 30.0, 120),  # 4.0083 s × 30 = 120.25
])
def test_a_loop_at_fps_is_its_duration_rounded_once_at_fps(client, request_length, fps, n_out):
    motion = capture_120fps(481)
    r = client.post("/v1/retime", json={"motion": motion_to_json(motion), "loop": True, "fps": fps,
                                        **request_length})
    assert r.status_code == 200, r.text[:500]
    out = motion_from_json(r.json()["motion"])
    wanted_s = request_length.get("duration_s") or request_length["factor"] * 481 / 120
    assert abs(n_out / fps - wanted_s) <= 0.5 / fps  # the nearest count at fps
    assert out.n_frames == n_out and out.frame_time == 1.0 / fps
    assert r.json()["frame_rate"]["n_frames"] == n_out


def test_the_check_counts_the_loop_at_fps_that_the_retime_makes(make_client, monkeypatch):
    """The check before any work counts the frames the retime makes: a loop at
    fps is made in a length the rate ratio divides (1204 input frames, 301 at
    30 fps, for 481 × 2.5), where the check counted round(2.5 · 481) = 1202 and
    300. Seen through CADENCE_MAX_FRAMES: 1203 let the check pass and the retime
    make 1204 frames."""
    from service.operations import Limits

    checked: list[tuple[int, str]] = []
    real = Limits.check_output_frames

    def spy(self, n_frames: int, *, what: str = "the result") -> None:
        checked.append((n_frames, what))
        real(self, n_frames, what=what)

    monkeypatch.setattr(Limits, "check_output_frames", spy)
    body = {"motion": motion_to_json(capture_120fps(481)), "loop": True, "fps": 30.0, "factor": 2.5}
    with make_client() as client:
        r = client.post("/v1/retime", json=body, headers={"Prefer": "respond-async"})  # the check alone
        assert r.status_code == 202, r.text[:300]
        assert (1204, "the retimed motion") in checked and (301, "the motion at 30 fps") in checked, checked
    with make_client(max_frames=1203) as client:
        r = client.post("/v1/retime", json=body)
        assert r.status_code in (413, 422) and "1204 frames" in r.json()["detail"], r.text[:300]
