"""The web page in a real browser, against a real server (issue 6).

Headless Debian chromium through playwright; the server is uvicorn on a free
loopback port with a temporary data directory (see conftest.py). The page sets
data-* attributes on what it draws; the tests read those, the canvases' pixels,
and the API's own answers, and check that they agree.
"""

from __future__ import annotations

import base64
import json
import re

import httpx
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore import BVHParseError, parse_bvh

pytestmark = pytest.mark.browser

# A canvas's RGBA pixels, read inside the page and sent as base64 (a plain
# array of a few hundred thousand numbers is slow through the protocol).
READ_PIXELS = """(id) => {
  const c = document.getElementById(id);
  const bytes = new Uint8Array(c.getContext('2d').getImageData(0, 0, c.width, c.height).data.buffer);
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return {w: c.width, h: c.height, cssW: c.getBoundingClientRect().width, b64: btoa(s)};
}"""


def pixels(page, canvas_id: str) -> tuple[np.ndarray, float]:
    """(height, width, 4) uint8 and the device pixel ratio the canvas was drawn at."""
    got = page.evaluate(READ_PIXELS, canvas_id)
    img = np.frombuffer(base64.b64decode(got["b64"]), dtype=np.uint8).reshape(got["h"], got["w"], 4)
    return img, got["w"] / got["cssW"]


def upload(page, path) -> str:
    page.set_input_files("#bvh-file", str(path))
    page.click("#upload-button")
    page.wait_for_selector("body[data-state='ready']", timeout=60_000)
    return page.get_attribute("body", "data-motion-id")


def test_walk_shows_its_cycle_band_and_heat_map(page, server, walk_bvh, screenshot):
    with page.expect_response(lambda r: r.url.endswith("/v1/cycles")) as cycles_response:
        motion_id = upload(page, walk_bvh)
    cycles = cycles_response.value.json()

    curves = page.locator("#curves")
    assert curves.get_attribute("data-drawn") == "true"
    # The band is the fundamental the API detected, one period wide.
    period = float(curves.get_attribute("data-period-frames"))
    assert period == pytest.approx(cycles["period_frames"])
    assert 60 < period < 240, "a walking stride at 120 fps lasts 0.5–2 s"
    start = float(curves.get_attribute("data-band-start-frame"))
    end = float(curves.get_attribute("data-band-end-frame"))
    assert end - start == pytest.approx(period, abs=1e-3)
    assert 0 <= start and end <= 359

    # ...and it is really painted: a column inside the band is mostly band grey,
    # a column well outside it has none of that grey.
    img, dpr = pixels(page, "curves")
    left, top, width, height = (float(v) for v in curves.get_attribute("data-plot-box").split())
    x0, x1 = (float(v) for v in curves.get_attribute("data-band-px").split())
    rows = slice(int((top + 2) * dpr), int((top + height - 2) * dpr))

    def grey_share(x_css: float) -> float:
        col = img[rows, int(x_css * dpr), :3].astype(int)
        grey = (np.abs(col - 217) <= 6).all(axis=1)  # white under 28% of rgb(120,120,120)
        return float(grey.mean())

    assert grey_share((x0 + x1) / 2) > 0.6
    outside = x1 + (left + width - x1) * 0.5 if (left + width - x1) > (x0 - left) else left + (x0 - left) * 0.5
    assert grey_share(outside) < 0.05

    # The curve is the selected channel from the stored motion.
    motion = httpx.get(f"{server}/v1/motions/{motion_id}").json()
    assert curves.get_attribute("data-channel") in motion["channels"]

    # The heat map: the image the API sent, every pixel painted by the colour map.
    page.wait_for_selector("#lct[data-drawn='true']")
    lct_el = page.locator("#lct")
    channel = lct_el.get_attribute("data-channel")
    lct = httpx.post(f"{server}/v1/lct", json={"motion_id": motion_id, "channels": [channel]}).json()
    coeff = np.asarray(lct["coefficients"], dtype=float)
    assert int(lct_el.get_attribute("data-blocks")) == coeff.shape[-2]
    assert int(lct_el.get_attribute("data-bins")) == coeff.shape[-1]
    img, dpr = pixels(page, "lct")
    h, w = img.shape[:2]
    centre = img[int(h * 0.3):int(h * 0.7), int(w * 0.3):int(w * 0.7)]
    assert ((centre[..., :3] < 250).any(axis=-1)).mean() > 0.99, "the middle of the heat map is painted"
    assert len(np.unique(centre[..., :3].reshape(-1, 3), axis=0)) > 5, "and not a flat colour"

    page.wait_for_selector("#autocorrelation[data-drawn='true']")
    assert int(page.get_attribute("#autocorrelation", "data-n-lags")) == len(cycles["autocorrelation"])
    page.wait_for_selector("#harmonics[data-drawn='true']")
    assert int(page.get_attribute("#harmonics", "data-partials")) >= 1
    for canvas_id in ("skeleton-input", "autocorrelation", "harmonics"):
        img, _ = pixels(page, canvas_id)
        ink = (img[..., :3] < 200).any(axis=-1).mean()  # dark enough to be a line, not the background
        assert ink > 0.005, f"{canvas_id} is blank"

    assert page.locator("#alerts .alert").count() == 0, page.inner_text("#alerts")
    assert page.console_errors == []
    screenshot(page, "walk-analysis")


def test_retime_runs_as_a_job_and_its_bvh_downloads(page, server, walk_bvh, screenshot):
    upload(page, walk_bvh)
    sent = []
    page.on("request", lambda r: sent.append((r.method, r.url, r.headers.get("prefer"))))
    page.check("#by-factor")
    page.fill("#retime-value", "2")
    page.select_option("#retime-method", "auto")
    page.check("#retime-loop")
    with page.expect_response(re.compile(r"/v1/jobs/[^/]+/result$"), timeout=120_000) as result_response:
        page.click("#retime-button")
    result = result_response.value.json()
    page.wait_for_selector("#retime-result[data-state='done']")

    # It went through the job API: an async POST, then polling the job.
    assert any(m == "POST" and u.endswith("/v1/retime") and p == "respond-async" for m, u, p in sent)
    assert any(m == "GET" and re.search(r"/v1/jobs/[^/]+$", u) for m, u, p in sent)
    assert page.eval_on_selector("#job-progress", "e => e.value") == pytest.approx(1.0)

    n_out = len(result["motion"]["data"][0])
    assert n_out == round(2 * 360)
    assert page.get_attribute("#retime-result", "data-n-frames") == str(n_out)
    # The report on the page is the report the job returned.
    report = result["report"]
    summary = page.inner_text("#retime-report")
    assert f"{report['n_frames_in']} → {n_out}" in summary
    assert report["method"] in summary
    quality = page.eval_on_selector_all(
        "#retime-quality tbody tr", "rs => rs.map(r => [...r.children].map(c => c.textContent))")
    assert [row[0] for row in quality] == [k.replace("_", " ") for k in report["quality"]]
    for row, (key, value) in zip(quality, report["quality"].items()):
        if isinstance(value, dict) and value.get("max") is not None:
            assert float(row[3].rstrip(" ⚠")) == pytest.approx(value["max"], rel=1e-3), key
    assert page.get_attribute("#curves", "data-series") == "2", "the result is overlaid on the input"
    assert page.is_visible("#skeleton-output")
    assert page.get_attribute("#skeleton-output", "data-drawn") == "true"

    # The retimed result's time × frequency image: same block, more blocks (paper Fig. 5).
    blocks_in = int(page.get_attribute("#lct", "data-blocks"))
    page.select_option("#lct-source", "retimed")
    page.wait_for_selector("#lct[data-source='retimed'][data-drawn='true']")
    assert int(page.get_attribute("#lct", "data-blocks")) > blocks_in

    sent.clear()
    with page.expect_download() as download:
        page.click("#download-bvh")
    # The BVH is the job's own result in the other form, not a second retime.
    result_path = result_response.value.url.split("/v1/")[-1]
    assert [(m, u.split("/v1/")[-1]) for m, u, _ in sent if "/v1/" in u] == [("GET", result_path)]
    text = open(download.value.path(), encoding="utf-8").read()
    retimed = parse_bvh(text)
    assert retimed.n_frames == n_out
    assert list(retimed.channels) == result["motion"]["channels"]
    assert download.value.suggested_filename.endswith(".bvh")

    with page.expect_download() as download:
        page.click("#download-json")
    saved = json.loads(open(download.value.path(), encoding="utf-8").read())
    assert len(saved["motion"]["data"][0]) == n_out

    assert page.locator("#alerts .alert").count() == 0, page.inner_text("#alerts")
    # Mid-stride for the picture (the README's docs/screenshots/cadence.png is this one).
    page.eval_on_selector("#scrub", "e => { e.value = 200; e.dispatchEvent(new Event('input')); }")
    assert page.get_attribute("#skeleton-input", "data-frame") == "200"
    assert page.get_attribute("#skeleton-output", "data-frame") == "200"
    screenshot(page, "retime")


def test_retime_to_a_duration_without_loop(page, walk_bvh):
    """The game-server request: this clip, 3.7 s long."""
    upload(page, walk_bvh)
    page.check("#by-duration")
    assert page.inner_text("#retime-value-label") == "Duration (s)"
    page.fill("#retime-value", "3.7")
    page.select_option("#retime-method", "lct")
    with page.expect_response(re.compile(r"/v1/jobs/[^/]+/result$"), timeout=120_000) as result_response:
        page.click("#retime-button")
    page.wait_for_selector("#retime-result[data-state='done']")
    result = result_response.value.json()
    fps = 1 / result["motion"]["frame_time"]
    n_out = int(page.get_attribute("#retime-result", "data-n-frames"))
    assert n_out == len(result["motion"]["data"][0]) == round(3.7 * fps)
    assert result["report"]["method"] == "lct"
    assert result["report"]["loop"] is False
    assert "lct" in page.inner_text("#retime-report")


def test_pick_a_stored_motion_and_a_missing_one(page, server, walk_bvh):
    stored = httpx.post(f"{server}/v1/motions", files={"file": walk_bvh.open("rb")}).json()["id"]
    page.click("#refresh-button")
    page.wait_for_function(
        "id => [...document.querySelectorAll('#stored-select option')].some(o => o.value === id)", arg=stored)
    page.select_option("#stored-select", stored)
    page.click("#load-button")
    page.wait_for_selector("body[data-state='ready']")
    assert page.get_attribute("body", "data-motion-id") == stored
    assert page.get_attribute("#curves", "data-drawn") == "true"

    page.goto("/?motion=no-such-motion")
    alert = page.locator("#alerts .alert").first
    alert.wait_for(state="visible")
    assert "no-such-motion" in alert.inner_text() and "404" in alert.inner_text()
    assert page.get_attribute("body", "data-state") == "error"
    assert page.is_disabled("#retime-button")


def test_malformed_bvh_shows_the_error_with_its_line(page, walk_bvh, tmp_path, screenshot):
    lines = walk_bvh.read_bytes().decode().splitlines(keepends=True)
    broken_line = next(i for i, l in enumerate(lines) if "OFFSET" in l and i > 5) + 1
    lines[broken_line - 1] = lines[broken_line - 1].replace("OFFSET", "OFFSET oops", 1)
    bad = tmp_path / "broken_walk.bvh"
    bad.write_text("".join(lines))
    with pytest.raises(BVHParseError) as parsed:
        parse_bvh(bad.read_text())
    assert parsed.value.line == broken_line

    page.set_input_files("#bvh-file", str(bad))
    page.click("#upload-button")
    alert = page.locator("#alerts .alert").first
    alert.wait_for(state="visible")
    text = alert.inner_text()
    assert f"line {broken_line}" in text
    assert "broken_walk.bvh" in text
    assert page.get_attribute("#alerts", "role") == "alert"
    assert page.get_attribute("body", "data-state") == "error"
    screenshot(page, "malformed-bvh")
    page.click("#alerts .alert button")  # dismissable
    assert page.locator("#alerts .alert").count() == 0

    # A factor past the server's range is refused by the input itself (its
    # max is the server's), with the browser's message and no request...
    upload(page, walk_bvh)
    page.check("#by-factor")
    page.wait_for_selector("#retime-value[data-range-from='contract']")
    page.fill("#retime-value", "100000")
    sent = []
    page.on("request", lambda r: "/v1/" in r.url and r.method == "POST" and sent.append(r.url))
    page.click("#retime-button")
    assert page.eval_on_selector("#retime-value", "e => e.validity.rangeOverflow && e.validationMessage !== ''")
    page.wait_for_timeout(300)
    assert sent == [] and page.locator("#alerts .alert").count() == 0
    # ...and an operation the API refuses is a visible message too, not silence
    # (the input's bound lifted, as on a server whose range the page could not read).
    page.eval_on_selector("#retime-value", "e => e.removeAttribute('max')")
    page.click("#retime-button")
    alert.wait_for(state="visible")
    assert "Retime" in alert.inner_text() and "factor" in alert.inner_text()
    assert page.get_attribute("#retime-result", "data-state") == "failed"


def _pendulum_bvh(*, fps: float, period_s: float, n_frames: int) -> str:
    """A Z-up pendulum with friction (paper Fig. 9–10): the rod swings about X
    with a known period and a decaying amplitude."""
    t = np.arange(n_frames) / fps
    swing = 35.0 * np.exp(-t / 3.0) * np.sin(2 * np.pi * t / period_s)
    rows = "\n".join(f"0 0 40 0 0 0 0 {a:.6f} 0" for a in swing)
    return (
        "HIERARCHY\nROOT Pivot\n{\n  OFFSET 0 0 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "  JOINT Rod\n  {\n    OFFSET 0 0 -10\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n      OFFSET 0 0 -10\n    }\n  }\n}\n"
        f"MOTION\nFrames: {n_frames}\nFrame Time: {1 / fps:.7f}\n{rows}\n"
    )


def test_a_pendulum_of_known_period_gets_a_band_one_period_wide(page, tmp_path):
    fps, period_s = 60.0, 1.0
    path = tmp_path / "pendulum_zup.bvh"
    path.write_text(_pendulum_bvh(fps=fps, period_s=period_s, n_frames=300))
    upload(page, path)
    assert page.input_value("#up-axis") == "Z", "a Z-up file stands upright"
    assert page.get_attribute("#curves", "data-channel") == "Rod.Xrotation"
    period = float(page.get_attribute("#curves", "data-period-frames"))
    assert period == pytest.approx(period_s * fps, rel=0.02)
    start = float(page.get_attribute("#curves", "data-band-start-frame"))
    end = float(page.get_attribute("#curves", "data-band-end-frame"))
    assert end - start == pytest.approx(period, abs=1e-3)


def test_stick_figure_is_the_forward_kinematics_of_the_file(page, server, walk_bvh):
    motion_id = upload(page, walk_bvh)
    motion = httpx.get(f"{server}/v1/motions/{motion_id}").json()
    frame = 137
    got = np.array(page.evaluate(
        """async ([m, f]) => {
             const fk = await import('/fk.js');
             const rig = fk.buildRig(m.skeleton, m.channels);
             return Array.from(fk.poseAt(rig, m.data, f));
           }""",
        [motion, frame],
    )).reshape(-1, 3)

    # Reference: scipy's intrinsic Euler rotations ("ZYX" upper case = intrinsic),
    # in each joint's own channel order; position channels replace the offset.
    rows = {name: i for i, name in enumerate(motion["channels"])}
    joints = motion["skeleton"]["joints"]
    world: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    points, ends = [], []
    for j in joints:
        t = np.array(j["offset"], dtype=float)
        order, angles = "", []
        for ch in j["channels"]:
            value = motion["data"][rows[f"{j['name']}.{ch}"]][frame]
            if ch.endswith("position"):
                t["XYZ".index(ch[0])] = value
            else:
                order += ch[0]
                angles.append(value)
        r = Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
        if j["parent"] is None:
            rw, pw = r, t
        else:
            pr, pp = world[j["parent"]]
            rw, pw = pr * r, pp + pr.apply(t)
        world[j["name"]] = (rw, pw)
        points.append(pw)
        if j["end_site"] is not None:
            ends.append(pw + rw.apply(j["end_site"]))
    want = np.array(points + ends)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, atol=1e-6 * np.abs(want).max())


def test_keyboard_drives_the_page(page, walk_bvh):
    upload(page, walk_bvh)
    # Tab order reaches every control, in reading order.
    page.focus("a.skip")  # the first stop on the page
    seen = []
    for _ in range(60):  # up to the last wanted control (more Tabs would wrap round to the skip link)
        page.keyboard.press("Tab")
        seen.append(page.evaluate("() => document.activeElement && document.activeElement.id"))
        if seen[-1] == "retime-button":
            break
    wanted = ["bvh-file", "upload-button", "stored-select", "load-button", "play-button", "scrub",
              "channel-select", "retime-value", "retime-method", "retime-loop", "retime-button"]
    positions = [seen.index(w) for w in wanted]
    assert positions == sorted(positions), seen
    # Every form control has a label.
    unlabelled = page.evaluate("""() => [...document.querySelectorAll('input, select')]
        .filter(e => !(e.labels && e.labels.length) && !e.getAttribute('aria-label')).map(e => e.id)""")
    assert unlabelled == []

    page.click("h1")  # focus leaves the controls
    frame0 = int(page.get_attribute("#skeleton-input", "data-frame"))
    page.keyboard.press("ArrowRight")
    assert int(page.get_attribute("#skeleton-input", "data-frame")) == frame0 + 1
    page.keyboard.press("Space")
    assert page.get_attribute("body", "data-playing") == "true"
    page.wait_for_function(
        "f => Number(document.getElementById('skeleton-input').dataset.frame) > f + 5", arg=frame0 + 1)
    page.focus("#scrub")
    page.keyboard.press("Space")
    assert page.get_attribute("body", "data-playing") == "false"
    before = int(page.get_attribute("#skeleton-input", "data-frame"))
    page.keyboard.press("ArrowRight")  # the range input's own step
    assert int(page.get_attribute("#skeleton-input", "data-frame")) == before + 1


@pytest.mark.parametrize("width,height,columns", [(1280, 800, 2), (390, 844, 1)])
def test_layout_is_readable_wide_and_narrow(page, walk_bvh, width, height, columns, screenshot):
    page.set_viewport_size({"width": width, "height": height})
    upload(page, walk_bvh)
    page.wait_for_selector("#lct[data-drawn='true']")
    lefts = page.eval_on_selector_all(".grid > .panel", "ps => ps.map(p => Math.round(p.getBoundingClientRect().left))")
    assert len(set(lefts)) == columns
    overflow = page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
    assert overflow <= 0, f"{overflow}px of horizontal scroll at {width}px"
    if columns == 1:
        screenshot(page, "narrow")
    else:
        # The first screen already shows the playback and the cycle band.
        for sel in ("#skeleton-input", "#curves"):
            box = page.locator(sel).bounding_box()
            assert box["y"] + box["height"] <= height, sel
