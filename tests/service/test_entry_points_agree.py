"""Every entry point gives one answer to the same bad motion (issue 13).

Two bad motions, sent through each door a motion comes in by:

* an **fps conflict**: a JSON motion whose ``fps`` (30) and ``frame_time``
  (1/120 s) describe two frame rates. Before, ``frame_time`` won silently
  everywhere (a 200 at 120 fps); now every door refuses it, naming both.
* a **NaN**: a JSON motion with the text ``NaN`` in ``data`` (Python's json
  writes and reads it; orjson refuses it, which made four doors answer 400
  ``malformed-json`` and ``POST /v1/jobs``, parsed by FastAPI, 422), and a BVH
  file with ``nan`` in a MOTION row.

The answer is the core's ``MotionValidationError`` / ``BVHParseError``: a 422 with
the same problem ``type`` and the same ``detail`` on every route, and the same
text on the CLI's stderr with a non-zero exit. (The CLI reads BVH only, so it
takes part in the BVH case.)

The core's own doors, every function that takes "a Motion or an array"
(``CORE_DOORS``), read it through ``motioncore._checks.motion_input``, and give
one answer each to the same two mistakes made in Python:

* an **fps conflict**: a Motion with an ``fps=`` that contradicts its frame time.
  One ``ParameterError`` (``parameter="fps"``), word for word, from each. Before,
  ``lct`` and ``detect_cycles`` used the given fps silently (``period_s``
  doubled at half the fps), ``retime`` said "disagrees", and harmonics allowed
  a 1e-6 difference.
* a **NaN** in an array: one ``MotionValidationError`` (``field="data"``) naming
  the channel and frame. Before, harmonics and the filters raised a
  ``ParameterError`` without either.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import pytest
from typer.testing import CliRunner

import numpy as np

import motioncore
from motioncore import BVHParseError, MotionValidationError, ParameterError, format_bvh, motion_to_json
from motioncore.filters import decompose_pose_signals
from service.cli import app as cli_app
from tests.service.conftest import assert_problem, walk_motion

BAD_CHANNEL, BAD_FRAME = 3, 7  # Hips.Zrotation, frame 7 from 0 (every door says "(0-based)"; BVH: its line 40)


def _conflict_text() -> str:
    return json.dumps({**motion_to_json(walk_motion()), "fps": 30.0, "frame_time": 1 / 120})


def _nan_text() -> str:
    obj = motion_to_json(walk_motion())
    obj["data"][BAD_CHANNEL][BAD_FRAME] = float("nan")
    text = json.dumps(obj)
    assert "NaN" in text  # the JSON text a Python client sends
    return text


def _nan_bvh() -> str:
    lines = format_bvh(walk_motion()).splitlines()
    row = lines.index("MOTION") + 3 + BAD_FRAME  # MOTION, Frames:, Frame Time:, then frame 0
    values = lines[row].split()
    values[BAD_CHANNEL] = "nan"
    lines[row] = " ".join(values)
    return "\n".join(lines) + "\n"


def _json(body: str) -> dict[str, Any]:
    return {"content": body.encode(), "headers": {"content-type": "application/json"}}


# Each door: (client, motion JSON text) -> response. The text is spliced in as is,
# so the NaN reaches the server exactly as a Python client's json.dumps writes it.
JSON_DOORS: dict[str, Callable[[Any, str], Any]] = {
    "POST /v1/retime (JSON)": lambda c, m: c.post("/v1/retime", **_json('{"factor": 2, "motion": ' + m + "}")),
    "POST /v1/retime (multipart, JSON file)": lambda c, m: c.post(
        "/v1/retime", files={"file": ("walk.json", m.encode(), "application/json")}, data={"factor": "2"}),
    "POST /v1/motions (JSON)": lambda c, m: c.post("/v1/motions", **_json(m)),
    "POST /v1/jobs (retime)": lambda c, m: c.post(
        "/v1/jobs", **_json('{"operation": "retime", "params": {"factor": 2, "motion": ' + m + "}}")),
    "POST /v1/retime (Prefer: respond-async)": lambda c, m: c.post(
        "/v1/retime", content=('{"factor": 2, "motion": ' + m + "}").encode(),
        headers={"content-type": "application/json", "prefer": "respond-async"}),
}


def _core_error(text: str) -> MotionValidationError:
    with pytest.raises(MotionValidationError) as info:
        motioncore.motion_from_json(json.loads(text))
    return info.value


@pytest.mark.parametrize("case, text, field, words", [
    ("fps conflict", _conflict_text(), "frame_time",
     "fps 30 and frame_time 0.00833333333 s disagree (frame_time is 120 fps)"),
    ("NaN", _nan_text(), "data", "non-finite value (nan) at channel 'Hips.Zrotation' (3), frame 7 (0-based)"),
])
def test_every_json_door_gives_the_cores_answer(make_client: Callable[..., Any], case: str, text: str,
                                                field: str, words: str) -> None:
    error = _core_error(text)
    assert error.field == field and words in str(error), str(error)
    answers = {}
    with make_client() as client:
        for door, send in JSON_DOORS.items():
            body = assert_problem(send(client, text), 422)
            answers[door] = (body["type"], body["detail"])
            # the field is the core's, under the request member it came in (motion.) or not (a file)
            assert body["field"].split(".")[-1] == field, (door, body)
        assert client.get("/v1/jobs").json()["total"] == 0  # no job was queued for a bad motion
        assert client.get("/v1/motions").json()["total"] == 0  # nor a motion stored
    assert set(answers.values()) == {("urn:cadence:problem:invalid-motion", str(error))}, answers


def test_the_nan_in_a_bvh_file_is_one_answer_on_every_door(make_client: Callable[..., Any], tmp_path: Path) -> None:
    text = _nan_bvh()
    with pytest.raises(BVHParseError) as info:
        motioncore.parse_bvh(text)
    detail = str(info.value)
    assert "'nan' in frame 7 (0-based; channel 'Hips.Zrotation') is not a finite number" in detail and info.value.line == 40
    with make_client() as client:
        answers = [
            client.post("/v1/retime", files={"file": ("walk.bvh", text.encode())}, data={"factor": "2"}),
            client.post("/v1/retime", files={"file": ("walk.bvh", text.encode())}, data={"factor": "2"},
                        headers={"prefer": "respond-async"}),
            client.post("/v1/motions", content=text.encode(), headers={"content-type": "application/x-bvh"}),
        ]
        for r in answers:
            body = assert_problem(r, 422)
            assert (body["type"], body["detail"], body["line"]) == ("urn:cadence:problem:bvh-parse-error", detail, 40)
    path = tmp_path / "walk.bvh"
    path.write_text(text)
    out = tmp_path / "out.bvh"
    result = CliRunner().invoke(cli_app, ["retime", str(path), "-o", str(out), "--factor", "2"])
    assert result.exit_code != 0 and detail in result.stderr and "Traceback" not in result.output
    assert not out.exists()


def test_an_agreeing_pair_is_still_one_motion_on_every_door(make_client: Callable[..., Any]) -> None:
    # Not every disagreement is a conflict: files write rounded frame times.
    obj = motion_to_json(walk_motion())
    text = json.dumps({**obj, "fps": 30.0, "frame_time": 0.0333333})
    with make_client() as client:
        for door, send in JSON_DOORS.items():
            r = send(client, text)
            assert r.status_code in (200, 201, 202), (door, r.text[:300])


@pytest.mark.parametrize("body", [
    b'{"factor": 2, "motion": {"fps": NaN, ',  # NaN, then not JSON
    '{"factor": 2, "motion": {"fps": NaN, "name": "caf\u00e9"}}'.encode("latin-1"),  # NaN, not UTF-8
    b'{"factor": 2, "motion": ' + b"[" * 100_000 + b"NaN" + b"]" * 100_000 + b"}",  # NaN past any nesting limit
])
def test_json_that_is_broken_besides_its_nan_is_still_malformed(client: Any, body: bytes) -> None:
    for path in ("/v1/retime", "/v1/motions"):
        problem = assert_problem(client.post(path, content=body, headers={"content-type": "application/json"}), 400)
        assert problem["type"] == "urn:cadence:problem:malformed-json"


# The core's doors: each takes the motion (a Motion or an array) and an fps (None: the motion's own).
CORE_DOORS: dict[str, Callable[[Any, Any], Any]] = {
    "retime": lambda m, fps: motioncore.retime(m, fps=fps, factor=2.0),
    "prepare_retime": lambda m, fps: motioncore.prepare_retime(m, fps=fps),
    "detect_cycles": lambda m, fps: motioncore.detect_cycles(m, fps=fps, track=False, per_channel=False),
    "decompose_harmonics": lambda m, fps: motioncore.decompose_harmonics(m, fps=fps, n_partials=2),
    "retime_harmonic": lambda m, fps: motioncore.retime_harmonic(m, fps=fps, n_frames_out=160),
    "lct": lambda m, fps: motioncore.lct(m, fps=fps, block_length=20),
    "equalize": lambda m, fps: motioncore.equalize(m, fps=fps, bands=[(0.0, 1.0, 0.5)], domain="dct"),
    "edit_harmonics": lambda m, fps: motioncore.edit_harmonics(m, fps=fps, gains={2: 0.0}, n_partials=2),
    "texture_gain": lambda m, fps: motioncore.texture_gain(m, fps=fps, gain=0.5, n_partials=2),
    "decompose_pose_signals": lambda m, fps: decompose_pose_signals(m, fps=fps, n_partials=2),
}


@pytest.mark.parametrize("ratio", [0.5, 1 + 1e-7])  # half the rate; a difference harmonics let pass (1e-6)
def test_every_core_door_refuses_a_contradicting_fps_alike(ratio: float) -> None:
    motion = walk_motion()
    wrong = motion.fps * ratio
    answers = {}
    for door, call in CORE_DOORS.items():
        with pytest.raises(ParameterError) as info:
            call(motion, wrong)
        answers[door] = (info.value.parameter, str(info.value))
    expected = ("fps", f"fps={wrong!r} contradicts the motion's frame time ({motion.fps:g} fps)")
    assert answers == dict.fromkeys(CORE_DOORS, expected)


@pytest.mark.parametrize("door", list(CORE_DOORS))
def test_every_core_door_takes_the_motions_own_fps_and_a_rounding_of_it(door: str) -> None:
    # Not every difference is a conflict: the same rate to 1e-12, or none given.
    motion = walk_motion()
    CORE_DOORS[door](motion, None)
    CORE_DOORS[door](motion, motion.fps * (1 + 1e-12))


def test_every_core_door_refuses_a_nan_alike() -> None:
    data = walk_motion().data.copy()
    data[BAD_CHANNEL, BAD_FRAME] = np.nan
    answers = {}
    for door, call in CORE_DOORS.items():
        with pytest.raises(MotionValidationError) as info:
            call(data, 30.0)
        answers[door] = (info.value.field, str(info.value))
    expected = ("data", f"data holds a non-finite value (nan) at channel {BAD_CHANNEL}, frame {BAD_FRAME} (0-based)")
    assert answers == dict.fromkeys(CORE_DOORS, expected)


def test_json_and_bvh_name_the_same_frame_of_a_nan(make_client: Callable[..., Any]) -> None:
    """Issue 14: a JSON body said "frame 7", the BVH "frame 8" for the same sample."""
    with make_client() as client:
        body = '{"factor": 2, "motion": ' + _nan_text() + "}"
        from_json = assert_problem(client.post("/v1/retime", content=body,
                                               headers={"Content-Type": "application/json"}), 422)["detail"]
        from_bvh = assert_problem(client.post("/v1/retime", files={"file": ("w.bvh", _nan_bvh())},
                                              data={"factor": "2"}), 422)["detail"]
    assert f"frame {BAD_FRAME} (0-based)" in from_json
    assert f"frame {BAD_FRAME} (0-based; channel 'Hips.Zrotation')" in from_bvh
