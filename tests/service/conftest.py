"""Service test fixtures: apps built by the factory, entered with their lifespan.

``client`` is ``TestClient(create_app(Settings(data_dir=tmp_path, ...)))``
entered as a context manager (so the store opens and the queue starts).
Backends are chosen by the ``backend_settings`` fixture (a dict of Settings
overrides); it gives the embedded default here, and a conftest or plugin may
override or parametrise it (e.g. over sqlite/postgres, inprocess/celery)
without touching the tests.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from motioncore import Joint, Motion, Skeleton, format_bvh, motion_to_json
from service.app import create_app
from service.settings import Settings

FPS = 30.0
PERIOD_FRAMES = 30


@pytest.fixture
def backend_settings() -> dict[str, Any]:
    """Settings overrides that select the store/queue backends (default: embedded)."""
    return {}


@pytest.fixture
def make_settings(tmp_path: Path, backend_settings: dict[str, Any]) -> Callable[..., Settings]:
    def make(**overrides: Any) -> Settings:
        # workers=0: jobs queue but never run, so tests that do not need a
        # worker do not pay for spawning one; job tests ask for workers=1.
        values = {"data_dir": tmp_path / "data", "workers": 0, **backend_settings, **overrides}
        return Settings(**values)

    return make


@pytest.fixture
def make_client(make_settings: Callable[..., Settings]) -> Callable[..., Any]:
    @contextmanager
    def make(settings: Settings | None = None, **overrides: Any) -> Iterator[TestClient]:
        app = create_app(settings if settings is not None else make_settings(**overrides))
        # raise_server_exceptions=False: a 500 must show up as a response the
        # test can assert on (it is always a bug), not only as a traceback.
        with TestClient(app, raise_server_exceptions=False) as client:
            yield client

    return make


@pytest.fixture
def client(make_client: Callable[..., Any]) -> Iterator[TestClient]:
    with make_client() as c:
        yield c


def walk_motion(n_frames: int = 4 * PERIOD_FRAMES, *, period_frames: float = PERIOD_FRAMES,
                phase: float = 0.0) -> Motion:
    """A small periodic 'walk': root moving forward plus sinusoidal joint angles,
    fundamental period ``period_frames`` at ``FPS``."""
    skeleton = Skeleton((
        Joint("Hips", None, (0.0, 90.0, 0.0),
              ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Zrotation", "Xrotation", "Yrotation")),
        Joint("LeftLeg", 1, (0.0, -45.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"), end_site=(0.0, -40.0, 0.0)),
        Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"),
              end_site=(0.0, -85.0, 0.0)),
    ))
    t = np.arange(n_frames)
    w = 2 * np.pi / period_frames
    rows = [
        0.1 * t,                                  # Xposition: slow drift
        90 + 2 * np.sin(2 * w * t + phase),       # Yposition: bob, twice per cycle
        np.zeros(n_frames),
        3 * np.sin(w * t + phase), 5 * np.cos(w * t + phase), np.zeros(n_frames),
        0.5 * np.sin(w * t), 30 * np.sin(w * t + phase) + 4 * np.sin(2 * w * t), 1.0 * np.cos(w * t),
        np.zeros(n_frames), 40 * np.sin(w * t + 0.5 + phase), np.zeros(n_frames),
        0.5 * np.sin(w * t + np.pi), 30 * np.sin(w * t + np.pi + phase), 1.0 * np.cos(w * t + np.pi),
    ]
    return Motion(np.array(rows), skeleton.channel_names(), 1.0 / FPS, skeleton)


@pytest.fixture
def walk() -> Motion:
    return walk_motion()


@pytest.fixture
def walk_json(walk: Motion) -> dict[str, Any]:
    return motion_to_json(walk)


@pytest.fixture
def walk_bvh(walk: Motion) -> bytes:
    return format_bvh(walk).encode()


def assert_problem(response: Any, status: int) -> dict[str, Any]:
    """The response is an RFC 9457 problem with ``status``; returns its body."""
    assert response.status_code == status, response.text[:500]
    assert response.headers["content-type"].startswith("application/problem+json"), response.headers
    body = response.json()
    assert body["status"] == status
    assert isinstance(body["title"], str) and body["title"]
    assert isinstance(body["type"], str) and body["type"]
    return body


# -- scale-out backends (issue 7, by "scale"): the same tests on Celery + PostgreSQL.
# CADENCE_TEST_BACKENDS=embedded,celery (or auto) runs every test here on both;
# the default stays embedded only. This rebinds ``backend_settings`` above to a
# fixture that gives {} for "embedded" and the Celery/PostgreSQL overrides for
# "celery" (tests marked embedded_only are skipped there).
from tests.distributed.backends import backend_settings, parametrize_backends, scale_cluster  # noqa: E402,F401,F811


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    parametrize_backends(metafunc)
