"""``cadence retime --fps`` on a clip with a bind pose frame 0 (CMU cgspeed):
locally and against a real server (uvicorn on loopback), the output frame rate
keeps the end segment apart where the retime kept it, and both answer the same
file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from motioncore import read_bvh, retime
from motioncore.frame_rate import resample_frame_rate
from service.cli import app
from tests.conftest import CORPUS, read_corpus_motion
from tests.service.test_client import _free_port, server_url  # noqa: F401  (the live-server fixture)

CLIP = "cmu_08_01_walk_cgspeed_dme"


def test_fps_keeps_a_bind_pose_frame_apart_locally_and_on_a_server(server_url: str,  # noqa: F811
                                                                   tmp_path: Path) -> None:
    motion = read_corpus_motion(CLIP)  # skips without the corpus
    source = tmp_path / "walk.bvh"
    source.write_bytes((CORPUS / f"{CLIP}.bvh").read_bytes())
    local, remote = tmp_path / "local.bvh", tmp_path / "remote.bvh"
    args = ["retime", str(source), "--factor", "2", "--fps", "50"]
    runner = CliRunner()
    assert runner.invoke(app, [*args, "-o", str(local)]).exit_code == 0
    result = runner.invoke(app, [*args, "-o", str(remote), "--url", server_url])
    assert result.exit_code == 0, result.output
    assert remote.read_text() == local.read_text()
    retimed = retime(motion, factor=2.0)
    expected = resample_frame_rate(retimed.motion, fps=50.0, ends=retimed.ends)
    got = read_bvh(local)
    assert got.n_frames == expected.n_frames
    np.testing.assert_allclose(got.data, expected.data, atol=1e-3)  # BVH's printed precision
    # frame 0 is the bind pose as the retime kept it, and frame 1 is the walk's, not a blend
    whole = resample_frame_rate(retimed.motion, fps=50.0, ends=None)
    np.testing.assert_allclose(got.data[:, 0], retimed.data[:, 0], atol=1e-3)
    assert np.abs(got.data[:, 1] - whole.data[:, 1]).max() > 0.1
