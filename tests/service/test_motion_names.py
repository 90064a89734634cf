"""Stored motions carry a name: the uploaded file's, or the upload's ``name`` parameter."""

from __future__ import annotations

from urllib.parse import unquote

from motioncore import motion_to_json
from tests.service.conftest import assert_problem, walk_motion


def test_an_uploaded_file_is_listed_by_its_name(client, walk_bvh):
    r = client.post("/v1/motions", files={"file": ("clips/walk_fwd.bvh", walk_bvh)})
    assert r.status_code in (200, 201), r.text
    assert r.json()["name"] == "walk_fwd.bvh"  # the file's name, without its folders
    listed = {m["id"]: m for m in client.get("/v1/motions", params={"limit": 1000}).json()["items"]}
    assert listed[r.json()["id"]]["name"] == "walk_fwd.bvh"
    bvh = client.get(f"/v1/motions/{r.json()['id']}", headers={"Accept": "application/x-bvh"})
    assert 'filename="walk_fwd.bvh"' in bvh.headers["content-disposition"]


def test_the_name_parameter_wins_and_the_first_name_stays(client):
    motion = motion_to_json(walk_motion(phase=0.61))
    first = client.post("/v1/motions", params={"name": "Läufer (rechts).bvh"}, json=motion)
    assert first.status_code == 201, first.text
    assert first.json()["name"] == "Läufer (rechts).bvh"
    # The id hashes the motion: the same motion under another name is the same motion.
    again = client.post("/v1/motions", params={"name": "other.bvh"}, json=motion)
    assert again.status_code == 200
    assert again.json()["id"] == first.json()["id"]
    assert again.json()["name"] == "Läufer (rechts).bvh"
    got = client.get(f"/v1/motions/{first.json()['id']}", headers={"Accept": "application/x-bvh"})
    disposition = got.headers["content-disposition"]
    assert 'filename="L_ufer (rechts).bvh"' in disposition  # the ASCII fallback
    assert unquote(disposition.split("filename*=UTF-8''", 1)[1]) == "Läufer (rechts).bvh"


def test_a_json_motion_without_a_name_has_none(client):
    r = client.post("/v1/motions", json=motion_to_json(walk_motion(phase=0.77)))
    assert r.status_code == 201
    assert r.json()["name"] is None
    got = client.get(f"/v1/motions/{r.json()['id']}", headers={"Accept": "application/x-bvh"})
    assert f'filename="{r.json()["id"]}.bvh"' in got.headers["content-disposition"]


def test_a_bad_name_is_a_422_that_says_why_and_stores_nothing(client):
    motion = motion_to_json(walk_motion(phase=0.91))
    before = client.get("/v1/motions").json()["total"]
    for bad in ("", "   ", "x" * 256, "tab\there.bvh"):
        r = client.post("/v1/motions", params={"name": bad}, json=motion)
        assert_problem(r, 422)
        assert "motion name" in r.json()["detail"]
        assert r.json()["field"] == "name"
    assert client.get("/v1/motions").json()["total"] == before


def test_a_result_is_named_from_the_stored_summary_without_reading_the_payload(client, walk_bvh):
    """A by-id BVH answer is named after the stored motion; the name is read
    from the summary alone, not from the whole stored record again."""
    stored = client.post("/v1/motions", files={"file": ("walk_fwd.bvh", walk_bvh)}).json()
    store = client.app.state.store
    payload_reads = []
    read_motion = store.get_motion
    store.get_motion = lambda motion_id: payload_reads.append(motion_id) or read_motion(motion_id)
    try:
        r = client.post("/v1/retime", json={"motion_id": stored["id"], "factor": 1.5, "method": "resample"},
                        headers={"Accept": "application/x-bvh"})
    finally:
        del store.get_motion
    assert r.status_code == 200, r.text[:300]
    assert r.headers["content-disposition"] == 'attachment; filename="walk_fwd_retimed.bvh"'
    assert payload_reads.count(stored["id"]) <= 1, payload_reads  # the motion itself; not again for its name
