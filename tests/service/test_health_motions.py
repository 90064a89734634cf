"""Health probes and /v1/motions through HTTP (TestClient with the lifespan)."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import motion_to_json, parse_bvh
from tests.conftest import corpus_files
from tests.service.conftest import assert_problem, walk_motion


def test_healthz_and_readyz(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    ready = client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json()["status"] == "ready"
    # readyz names the store backend the app was started with (sqlite or postgres)
    assert ready.json()["store"] == client.app.state.settings.store_backend


def test_upload_bvh_file_returns_201_summary_and_location(client, walk, walk_bvh):
    r = client.post("/v1/motions", files={"file": ("walk.bvh", walk_bvh, "application/octet-stream")})
    assert r.status_code == 201, r.text
    body = r.json()
    assert r.headers["location"] == f"/v1/motions/{body['id']}"
    assert body["n_frames"] == walk.n_frames
    assert body["n_channels"] == walk.n_channels
    assert body["channels"] == list(walk.channels)
    assert body["fps"] == pytest.approx(walk.fps)
    assert body["duration_s"] == pytest.approx(walk.n_frames / walk.fps)
    assert body["skeleton"]["n_joints"] == 4
    assert body["skeleton"]["roots"] == ["Hips"]
    assert body["skeleton"]["n_end_sites"] == 2


@pytest.mark.embedded_only  # asserts store totals
def test_same_motion_twice_gives_same_id_and_other_motion_another(client, walk_bvh, walk_json):
    first = client.post("/v1/motions", files={"file": ("a.bvh", walk_bvh)})
    again = client.post("/v1/motions", files={"file": ("b.bvh", walk_bvh)})
    assert first.status_code == 201
    assert again.status_code == 200  # already stored: same id, nothing new
    assert again.json()["id"] == first.json()["id"]
    # The JSON form of the same parsed motion is the same content.
    parsed = parse_bvh(walk_bvh.decode())
    as_json = client.post("/v1/motions", json=motion_to_json(parsed))
    assert as_json.json()["id"] == first.json()["id"]
    other = client.post("/v1/motions", json=motion_to_json(walk_motion(phase=0.3)))
    assert other.status_code == 201
    assert other.json()["id"] != first.json()["id"]
    assert client.get("/v1/motions").json()["total"] == 2


def test_upload_json_and_raw_bvh_body(client, walk_json, walk_bvh):
    r = client.post("/v1/motions", json={"motion": walk_json})
    assert r.status_code == 201
    raw = client.post("/v1/motions", content=walk_bvh, headers={"content-type": "application/x-bvh"})
    assert raw.status_code in (200, 201)
    assert raw.json()["n_frames"] == len(walk_json["data"][0])


def test_get_motion_json_and_bvh_round_trip(client, walk, walk_bvh):
    motion_id = client.post("/v1/motions", files={"file": ("w.bvh", walk_bvh)}).json()["id"]
    as_json = client.get(f"/v1/motions/{motion_id}")
    assert as_json.status_code == 200
    assert as_json.headers["content-type"].startswith("application/json")
    body = as_json.json()
    assert body["channels"] == list(walk.channels)
    np.testing.assert_allclose(np.array(body["data"]), walk.data, rtol=1e-6, atol=1e-6)
    as_bvh = client.get(f"/v1/motions/{motion_id}", headers={"accept": "application/x-bvh"})
    assert as_bvh.status_code == 200
    assert as_bvh.headers["content-type"].startswith("application/x-bvh")
    back = parse_bvh(as_bvh.text)
    assert back.channels == walk.channels
    np.testing.assert_allclose(back.data, walk.data, atol=1e-5)
    # q-values: BVH preferred over JSON.
    prefer = client.get(f"/v1/motions/{motion_id}", headers={"accept": "application/json;q=0.5, application/x-bvh"})
    assert prefer.headers["content-type"].startswith("application/x-bvh")
    assert_problem(client.get(f"/v1/motions/{motion_id}", headers={"accept": "image/png"}), 406)
    # Content-addressed: the ETag never changes for an id, so a revalidation is 304.
    etag = as_json.headers["etag"]
    assert etag != as_bvh.headers["etag"]
    assert client.get(f"/v1/motions/{motion_id}", headers={"if-none-match": etag}).status_code == 304


def test_motion_without_skeleton_and_unwritable_names_is_406_as_bvh(client):
    motion = {"fps": 30, "channels": ["a", "b"], "data": [[0, 1, 2], [3, 4, 5]]}
    motion_id = client.post("/v1/motions", json=motion).json()["id"]
    body = assert_problem(client.get(f"/v1/motions/{motion_id}", headers={"accept": "application/x-bvh"}), 406)
    assert "BVH" in body["detail"]


@pytest.mark.embedded_only  # asserts store totals
def test_list_paged_newest_first(client):
    ids = [client.post("/v1/motions", json=motion_to_json(walk_motion(n_frames=40, phase=p))).json()["id"]
           for p in (0.1, 0.2, 0.3)]
    page = client.get("/v1/motions", params={"limit": 2, "offset": 0}).json()
    assert page["total"] == 3 and page["limit"] == 2
    assert [m["id"] for m in page["items"]] == ids[::-1][:2]
    rest = client.get("/v1/motions", params={"limit": 2, "offset": 2}).json()
    assert [m["id"] for m in rest["items"]] == ids[:1]
    assert_problem(client.get("/v1/motions", params={"limit": 0}), 422)


def test_delete_then_404(client, walk_json):
    motion_id = client.post("/v1/motions", json=walk_json).json()["id"]
    assert client.delete(f"/v1/motions/{motion_id}").status_code == 204
    assert_problem(client.get(f"/v1/motions/{motion_id}"), 404)
    assert_problem(client.delete(f"/v1/motions/{motion_id}"), 404)


@pytest.mark.embedded_only  # asserts store totals
def test_malformed_bvh_is_422_with_line_and_column(client, walk_bvh):
    bad = walk_bvh.replace(b"OFFSET 0 90 0", b"OFFSET 0 abc 0", 1)
    assert bad != walk_bvh
    body = assert_problem(client.post("/v1/motions", files={"file": ("bad.bvh", bad)}), 422)
    assert body["line"] == 4  # HIERARCHY, ROOT, {, OFFSET
    assert body["column"] == bad.split(b"\n")[3].index(b"abc") + 1
    assert client.get("/v1/motions").json()["total"] == 0


def test_invalid_json_motion_names_the_field(client):
    body = assert_problem(client.post("/v1/motions", json={"fps": -1, "channels": ["a"], "data": [[1, 2]]}), 422)
    assert "fps" in (body.get("field") or "") or "fps" in body["detail"]
    body = assert_problem(client.post("/v1/motions", json={"fps": 30, "channels": ["a", "b"], "data": [[1, 2], [3]]}),
                          422)
    assert body.get("field")


def test_malformed_json_and_wrong_media_type(client):
    assert_problem(client.post("/v1/motions", content=b"{nope", headers={"content-type": "application/json"}), 400)
    assert_problem(client.post("/v1/motions", content=b"x", headers={"content-type": "image/png"}), 415)
    assert_problem(client.post("/v1/motions", files={"other": ("x.bvh", b"HIERARCHY")}), 422)
    assert_problem(client.post("/v1/motions", files={"file": ("x.bvh", b"")}), 422)


@pytest.mark.embedded_only  # asserts store totals
def test_limits_413_and_422(make_client, walk_bvh, walk_json):
    with make_client(max_upload_bytes=1000) as c:
        body = assert_problem(c.post("/v1/motions", files={"file": ("w.bvh", walk_bvh)}), 413)
        assert "1000" in body["detail"]
        assert c.get("/v1/motions").json()["total"] == 0
    with make_client(max_frames=50) as c:
        body = assert_problem(c.post("/v1/motions", json=walk_json), 422)
        assert "50" in body["detail"] and body["limit_name"] == "max_frames"
    with make_client(max_channels=4) as c:
        assert assert_problem(c.post("/v1/motions", json=walk_json), 422)["limit_name"] == "max_channels"
    with make_client(max_stored_motions=1) as c:
        assert c.post("/v1/motions", json=walk_json).status_code == 201
        assert c.post("/v1/motions", json=walk_json).status_code == 200  # same motion: no new row
        other = motion_to_json(walk_motion(phase=1.0))
        assert assert_problem(c.post("/v1/motions", json=other), 422)["limit_name"] == "max_stored_motions"
        assert c.get("/v1/motions").json()["total"] == 1


def test_stored_motions_survive_restart(make_client, make_settings, walk_json):
    settings = make_settings()
    with make_client(settings) as c:
        motion_id = c.post("/v1/motions", json=walk_json).json()["id"]
    with make_client(settings) as c:
        r = c.get(f"/v1/motions/{motion_id}")
        assert r.status_code == 200
        assert r.json()["data"] == walk_json["data"]


def test_unknown_route_and_method_are_problems(client):
    assert_problem(client.get("/v1/nothing-here"), 404)
    assert_problem(client.put("/v1/motions"), 405)


@pytest.mark.corpus
@pytest.mark.parametrize("path", corpus_files() or [None], ids=lambda p: p.name if p else "no-corpus")
def test_upload_every_corpus_file(client, path):
    if path is None or not path.is_file():
        pytest.skip("corpus absent")
    raw = path.read_bytes()
    r = client.post("/v1/motions", files={"file": (path.name, raw)})
    assert r.status_code == 201, r.text[:500]
    summary = r.json()
    reference = parse_bvh(raw)
    assert summary["n_frames"] == reference.n_frames
    assert summary["channels"] == list(reference.channels)
    assert summary["frame_time"] == reference.frame_time


def test_last_resort_handler_is_problem_500(make_settings):
    from fastapi.testclient import TestClient

    from service.app import create_app

    app = create_app(make_settings())

    @app.get("/v1/boom")
    def boom() -> None:
        raise RuntimeError("a bug")

    app.router.routes.insert(0, app.router.routes.pop())  # before the web page's catch-all mount

    with TestClient(app, raise_server_exceptions=False) as c:
        body = assert_problem(c.get("/v1/boom"), 500)
        assert "RuntimeError" in body["detail"] and "a bug" not in body["detail"]  # no internals leak


def test_readyz_503_when_the_store_fails(client):
    client.app.state.store.close()  # the file no longer answers
    body = assert_problem(client.get("/readyz"), 503)
    assert "store" in body["detail"]
    assert client.get("/healthz").status_code == 200  # liveness does not depend on it


def test_web_page_is_served_at_root_after_the_api(client):
    from service.app import STATIC_DIR

    assert (STATIC_DIR / "index.html").is_file()  # package data: its absence is a packaging bug
    page = client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert client.get("/healthz").json() == {"status": "ok"}  # the mount shadows no route


def test_upload_json_file_part(client, walk_json, walk):
    import orjson

    r = client.post("/v1/motions", files={"file": ("walk.json", orjson.dumps(walk_json), "application/json")})
    assert r.status_code == 201, r.text[:300]
    assert r.json()["n_frames"] == walk.n_frames and r.json()["skeleton"]["n_joints"] == 4
    bad = assert_problem(client.post("/v1/motions", files={"file": ("bad.json", b"{not json")}), 400)
    assert "JSON" in bad["detail"]


def test_upload_reports_bvh_warnings_and_the_rows_win(client, fixtures_dir):
    raw = (fixtures_dir / "frames_count_mismatch.bvh").read_bytes()
    r = client.post("/v1/motions", files={"file": ("mismatch.bvh", raw, "application/octet-stream")})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["n_frames"] == 3
    assert len(body["warnings"]) == 1 and "Frames: 5" in body["warnings"][0]
    # the warning belongs to that upload, not to the stored motion
    listed = client.get("/v1/motions").json()["items"]
    assert all("warnings" not in m or m["warnings"] == [] for m in listed)
    clean = client.post("/v1/motions", content=raw.replace(b"Frames: 5", b"Frames: 3"),
                        headers={"Content-Type": "application/x-bvh"})
    assert clean.status_code == 200 and clean.json()["id"] == body["id"] and clean.json()["warnings"] == []


def test_head_answers_like_get_without_a_body(client, walk_bvh):
    stored = client.post("/v1/motions", files={"file": ("walk.bvh", walk_bvh)}).json()
    for path, headers in ((f"/v1/motions/{stored['id']}", {}),
                          (f"/v1/motions/{stored['id']}", {"Accept": "application/x-bvh"}),
                          ("/healthz", {}), ("/v1/motions", {}), ("/", {})):
        get = client.get(path, headers=headers)
        head = client.head(path, headers=headers)
        assert head.status_code == get.status_code == 200, path
        assert head.content == b""
        for name in ("content-type", "content-length", "etag", "content-disposition"):
            assert head.headers.get(name) == get.headers.get(name), (path, name)
    missing = client.head("/v1/motions/m0000000000000000000000000000000")
    assert missing.status_code == 404 and missing.content == b""
    assert missing.headers["content-type"].startswith("application/problem+json")
