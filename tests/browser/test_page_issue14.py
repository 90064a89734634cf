"""The page's fixes from issue 14, in a real browser against a real server.

Each test reads what the page drew (data-* attributes, canvas pixels, element
boxes) and checks it against the API's own answer, at the size where the
problem showed: the Dismiss button on a phone, the harmonic legend over the
k = 1 and k = 2 curves, the LCT's padded block past the clip's end, the
result's playback out of view after Retime, unnamed batch outputs, and a
retime report whose new string fields must show, the server's cadence
warning under the players, the factor input's range and the harmonic plot's
y-axis label.
"""

from __future__ import annotations

import json
import re

import httpx
import numpy as np
import pytest

from motioncore import parse_bvh

from .test_page import pixels, upload

pytestmark = pytest.mark.browser

PHONE = {"width": 390, "height": 844}


def _box(page, selector: str, attr: str) -> tuple[float, float, float, float]:
    left, top, width, height = (float(v) for v in page.get_attribute(selector, attr).split())
    return left, top, width, height


def _sine_bvh(*, fps: float, period_s: float, n_frames: int) -> str:
    """One joint swinging about X with a known period: a second, quick motion for the batch."""
    t = np.arange(n_frames) / fps
    rows = "\n".join(f"0 0 0 0 {30 * np.sin(2 * np.pi * v / period_s):.6f} 0" for v in t)
    return ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
            "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            "  End Site\n  {\n    OFFSET 0 10 0\n  }\n}\n"
            f"MOTION\nFrames: {n_frames}\nFrame Time: {1 / fps:.7f}\n{rows}\n")


def test_dismiss_stays_one_line_on_a_phone(page, tmp_path, screenshot):
    page.set_viewport_size(PHONE)
    bad = tmp_path / "a_motion_file_with_a_rather_long_name_that_fails.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 oops\n}\n")
    page.set_input_files("#bvh-file", str(bad))
    page.click("#upload-button")
    page.locator("#alerts .alert").first.wait_for(state="visible")
    got = page.eval_on_selector("#alerts .alert button", """b => {
        const cs = getComputedStyle(b);
        const pad = parseFloat(cs.paddingTop) + parseFloat(cs.paddingBottom)
                  + parseFloat(cs.borderTopWidth) + parseFloat(cs.borderBottomWidth);
        const r = b.getBoundingClientRect();
        const alert = b.closest('.alert').getBoundingClientRect();
        return {content: r.height - pad, line: parseFloat(cs.lineHeight) || 1.4 * parseFloat(cs.fontSize),
                overflow: b.scrollWidth - b.clientWidth, right: r.right, alertRight: alert.right};
    }""")
    assert got["content"] < 1.5 * got["line"], f"the button wraps: {got}"
    assert got["overflow"] <= 0
    assert got["right"] <= got["alertRight"] + 0.5
    # The message, not the button, takes the narrow width: it wraps over several lines.
    msg_height = page.locator("#alerts .alert-text").bounding_box()["height"]
    assert msg_height > 2 * got["line"]
    assert page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth") <= 0
    screenshot(page, "issue14-dismiss-phone", full_page=False)


def test_harmonic_legend_sits_above_the_curves(page, walk_bvh):
    upload(page, walk_bvh)
    page.wait_for_selector("#harmonics[data-drawn='true']")
    assert int(page.get_attribute("#harmonics", "data-partials")) >= 2
    pl, pt, pw, ph = _box(page, "#harmonics", "data-plot-box")
    ll, lt, lw, lh = _box(page, "#harmonics", "data-legend-box")
    assert lh > 0 and lw > 0
    assert lt + lh <= pt, "the legend ends above the plot's top"
    assert ll + lw <= pl + pw + 0.5
    img, dpr = pixels(page, "harmonics")

    def dark(x0, y0, x1, y1) -> int:  # near-black text pixels (#222); no curve colour is this dark
        part = img[int(y0 * dpr):int(y1 * dpr), int(x0 * dpr):int(x1 * dpr), :3]
        return int((part.max(axis=-1) < 80).sum())

    assert dark(ll, lt, ll + lw, lt + lh) > 50, "the legend's labels are drawn"
    assert dark(pl + 3, pt + 3, pl + pw - 3, pt + ph - 3) == 0, "no text over the curves"
    # The channel curve's legend (input / retimed) follows the same rule.
    ct = _box(page, "#curves", "data-plot-box")[1]
    clt, clh = _box(page, "#curves", "data-legend-box")[1::2]
    assert clt + clh <= ct


def test_lct_image_stops_at_the_clip_end(page, server, walk_bvh):
    motion_id = upload(page, walk_bvh)
    page.wait_for_selector("#lct[data-drawn='true']")
    channel = page.get_attribute("#lct", "data-channel")
    lct = httpx.post(f"{server}/v1/lct", json={"motion_id": motion_id, "channels": [channel]}).json()
    n, block, fps, n_blocks = lct["n_frames"], lct["block_length"], lct["fps"], lct["n_blocks"]
    pad = n_blocks * block - n
    assert pad > 0, "the fixture's last block holds padding (else this test shows nothing)"
    assert float(page.get_attribute("#lct", "data-t-end")) == pytest.approx(n / fps)
    assert int(page.get_attribute("#lct", "data-pad-frames")) == pad
    assert int(page.get_attribute("#lct", "data-end-block")) == n_blocks - 1

    left, top, width, height = _box(page, "#lct", "data-plot-box")
    spans = [tuple(float(v) for v in s.split("-")) for s in page.get_attribute("#lct", "data-block-px").split()]
    assert len(spans) == n_blocks
    assert spans[0][0] == pytest.approx(left, abs=0.2)
    assert spans[-1][1] == pytest.approx(left + width, abs=0.2), "the image ends where the axis ends: the clip's end"
    # Each block is as wide as the frames of the clip it holds: the last one, n − (B−1)·N of N.
    full = spans[0][1] - spans[0][0]
    assert full == pytest.approx(width * block / n, rel=1e-3)
    assert spans[-1][1] - spans[-1][0] == pytest.approx(full * (n - (n_blocks - 1) * block) / block, rel=1e-2)

    # The end block is hatched grey; the others are the colour map (which holds no grey).
    img, dpr = pixels(page, "lct")
    rows = slice(int((top + 2) * dpr), int((top + height - 2) * dpr))

    def grey_share(x0: float, x1: float) -> float:
        part = img[rows, int((x0 + 2) * dpr):int((x1 - 2) * dpr), :3].astype(int)
        grey = (np.ptp(part, axis=-1) <= 12) & (part.mean(axis=-1) > 110) & (part.mean(axis=-1) < 200)
        return float(grey.mean())

    assert grey_share(*spans[-1]) > 0.05
    for span in spans[:-1]:
        assert grey_share(*span) < 0.005
    # Nothing of the image past the plot's right edge (up to the colour bar).
    gap = img[rows, int((left + width + 2) * dpr):int((left + width + 8) * dpr), :3]
    assert (gap >= 250).all()
    assert "not drawn" in page.inner_text("#lct-summary")


def _retime(page, factor: str = "2"):
    page.check("#by-factor")
    page.fill("#retime-value", factor)
    page.locator("#retime-button").scroll_into_view_if_needed()
    assert page.locator("#skeleton-input").bounding_box()["y"] < 0 or page.viewport_size["height"] > 2000, \
        "the players are out of view when Retime is pressed"
    with page.expect_response(re.compile(r"/v1/jobs/[^/]+/result$"), timeout=120_000) as result_response:
        page.click("#retime-button")
    page.wait_for_selector("#retime-result[data-state='done']")
    return result_response.value.json()


def _wait_result_player_in_view(page):
    # Smooth scrolling: wait until the retimed player is wholly on screen.
    page.wait_for_function("""() => {
        const r = document.getElementById('skeleton-output').getBoundingClientRect();
        return r.height > 0 && r.top >= 0 && r.bottom <= window.innerHeight;
    }""", timeout=5_000)


def test_retime_brings_the_result_playback_into_view_on_a_phone(page, walk_bvh, screenshot):
    """(At 1280 × 800 the same is checked by the report test below.)"""
    page.set_viewport_size(PHONE)
    upload(page, walk_bvh)
    _retime(page)
    _wait_result_player_in_view(page)
    assert page.is_visible("#report-link-row")
    screenshot(page, "issue14-after-retime-phone", full_page=False)


def _number_after(text: str, label: str) -> float:
    m = re.search(re.escape(label) + r" (-?[0-9.]+(?:e-?[0-9]+)?)", text)
    assert m, f"{label!r} not in {text!r}"
    return float(m.group(1))


def _assert_root_rows_show_the_numbers(page, report) -> None:
    """The root motion rows give the speeds, turning rate and per-cycle travel
    (rounded, with units), not only the joint's name."""
    rows = dict(page.eval_on_selector_all("#retime-report tbody tr",
                                          "rs => rs.map(r => [r.children[0].textContent, r.children[1].textContent])"))
    root = report["root_motion"]
    shown = rows["root motion"]
    assert shown.startswith(f"{root['joint']}: ") and "units/s" in shown and "°/s" in shown, shown
    for label, key in (("forward", "forward_speed_per_s"), ("sideways", "sideways_speed_per_s"),
                       ("turning", "turn_rate_deg_per_s")):
        assert _number_after(shown, label) == pytest.approx(root[key], rel=5e-3, abs=1e-9), label
    if root.get("per_cycle"):
        per_cycle = rows["root per cycle"]
        assert _number_after(per_cycle, "forward") == pytest.approx(root["per_cycle"]["forward"], rel=5e-3)
        assert "°" in per_cycle and "units" in per_cycle
    velocity = rows["root velocity (world)"]
    for channel, v in report["root_velocity_per_s"].items():
        assert _number_after(velocity, channel) == pytest.approx(v, rel=5e-3, abs=1e-9), channel


def test_report_shows_every_string_field_it_gets(page, walk_bvh, screenshot):
    """Today's report through the real server, then one with fields a newer
    server might add (a string in a nested object, a list of strings), by
    rewriting the job's result in the browser. Warnings are the server's own:
    see the cadence test below."""
    upload(page, walk_bvh)
    real = _retime(page)["report"]
    _wait_result_player_in_view(page)  # at the desktop size too
    text = page.inner_text("#retime-report")
    for key, value in real.items():
        if isinstance(value, str) and value:
            assert value in text, key
    for note in real.get("notes", []):
        assert note in text
    _assert_root_rows_show_the_numbers(page, real)
    first = page.eval_on_selector("#retime-report tbody tr", "r => [...r.children].map(c => c.textContent)")
    assert first[0] == "ran" and first[1].startswith(real["path"]), (first, real["path"], real["method"])

    def newer(route):
        response = route.fetch()
        body = response.json()
        # The walkthrough's report: the path that ran is not the method's name.
        body["report"] = {**body["report"], "path": "overlap-add", "method": "lct", "method_requested": "auto",
                          "future_field": "overlap-add",
                          "lct": {**(body["report"].get("lct") or {}), "block_source": "fundamental"},
                          "future_list": ["first thing", "second thing"]}
        route.fulfill(response=response, body=json.dumps(body), content_type="application/json")

    page.route(re.compile(r".*/v1/jobs/[^/]+/result$"), newer)
    _retime(page)
    rows = page.eval_on_selector_all("#retime-report tbody tr", "rs => rs.map(r => [r.children[0].textContent, "
                                     "r.children[1].textContent, r.children[1].className])")
    shown = {(name, value) for name, value, _ in rows}
    # Say what ran: the path first, then the method and what was asked; no second "path" row.
    assert rows[0][:2] == ["ran", "overlap-add (method lct, asked: auto)"], rows[:3]
    assert not [name for name, _, _ in rows if name in ("method", "path")]
    assert ("future field", "overlap-add") in shown
    assert ("LCT block source", "fundamental") in shown
    assert {("future list", "first thing"), ("future list", "second thing")} <= shown
    assert page.locator("#alerts .alert").count() == 0


@pytest.mark.parametrize("method", ["resample", "reparam"])
def test_a_changed_cadence_is_warned_under_the_players(page, walk_bvh, screenshot, method):
    """The server's own answer, untouched: a cadence-changing method ×2 sends
    report.cadence "changed: steps slow down ...; feet will slide ...", which
    the page shows under the players and flags in the report, right after the
    method; the default method keeps the cadence, and the warning goes away."""
    upload(page, walk_bvh)
    page.select_option("#retime-method", method)
    report = _retime(page)["report"]
    assert report["cadence"].startswith("changed: steps slow down") and "feet will slide" in report["cadence"]
    page.wait_for_selector("#playback-warnings", state="visible")
    assert page.eval_on_selector_all("#playback-warnings li", "ls => ls.map(l => l.textContent)") == \
        [report["cadence"]]
    box = page.locator("#playback-warnings").bounding_box()
    assert box["y"] > page.locator("#skeleton-output").bounding_box()["y"], "under the players"
    rows = page.eval_on_selector_all("#retime-report tbody tr", "rs => rs.map(r => [r.children[0].textContent, "
                                     "r.children[1].textContent, r.children[1].className])")
    assert rows[1] == ["cadence", report["cadence"], "warn"], rows[:3]
    screenshot(page, f"issue14-cadence-warning-{method}")

    page.select_option("#retime-method", "auto")
    kept = _retime(page)["report"]
    assert kept["cadence"].startswith("kept")
    assert page.is_hidden("#playback-warnings")
    rows = page.eval_on_selector_all("#retime-report tbody tr", "rs => rs.map(r => [r.children[0].textContent, "
                                     "r.children[1].className])")
    assert rows[1] == ["cadence", ""]


def test_the_factor_input_takes_the_servers_range(page, server, walk_bvh):
    """The server's contract says the factor range (0.25-8 by default); the
    input's min/max are that range, and a duration's are it times the clip's
    length, so the browser refuses what the server would answer 422 to."""
    params = httpx.get(f"{server}/openapi.json").json()["components"]["schemas"]["RetimeParams"]
    factor = params["properties"]["factor"]
    number = next(s for s in [factor, *factor.get("anyOf", [])] if "maximum" in s)
    # The open minimum is stated where loop is not true (a loop may be shorter).
    open_minimum = params["else"]["properties"]["factor"]["minimum"]
    page.wait_for_selector("#retime-value[data-range-from='contract']")
    assert float(page.get_attribute("#retime-value", "min")) == open_minimum == 0.25
    assert float(page.get_attribute("#retime-value", "max")) == number["maximum"]
    upload(page, walk_bvh)
    page.check("#by-duration")
    summary = httpx.get(f"{server}/v1/motions/{page.get_attribute('body', 'data-motion-id')}").json()
    duration_s = len(summary["data"][0]) * summary["frame_time"]
    assert float(page.get_attribute("#retime-value", "min")) == pytest.approx(0.25 * duration_s, rel=1e-5)
    assert float(page.get_attribute("#retime-value", "max")) == pytest.approx(number["maximum"] * duration_s,
                                                                               rel=1e-5)
    page.check("#by-factor")
    page.fill("#retime-value", "0.1")
    assert page.eval_on_selector("#retime-value", "e => e.validity.rangeUnderflow")


def test_the_harmonic_y_label_is_whole_and_inside_the_canvas(page, walk_bvh):
    upload(page, walk_bvh)
    page.wait_for_selector("#harmonics[data-drawn='true']")
    canvas = page.locator("#harmonics").bounding_box()
    label = page.get_attribute("#harmonics", "data-ylabel")
    assert label is not None and label.startswith("a_k(t), ")
    unit = label.removeprefix("a_k(t), ")
    assert unit, label
    left, top, width, height = _box(page, "#harmonics", "data-ylabel-box")
    assert left >= 0 and top >= 0, (left, top)
    assert top + height <= canvas["height"] + 0.5, (top, height, canvas["height"])
    pl, _, _, _ = _box(page, "#harmonics", "data-plot-box")
    assert left + width <= pl, "the label stays left of the plot"


def test_batch_outputs_are_listed_by_name(page, server, walk_bvh, tmp_path, screenshot):
    page.set_viewport_size(PHONE)
    sine = tmp_path / "swing.bvh"
    sine.write_text(_sine_bvh(fps=60.0, period_s=1.0, n_frames=240))
    swing_id = httpx.post(f"{server}/v1/motions", files={"file": ("swing.bvh", sine.read_bytes())}).json()["id"]
    walk_id = upload(page, walk_bvh)
    page.click("#batch-refresh")
    page.wait_for_function("id => [...document.querySelectorAll('#batch-motions input')].some(c => c.value === id)",
                           arg=swing_id)
    page.locator("#batch-motions input").evaluate_all("cs => cs.forEach(c => { c.checked = false; })")
    for motion_id in (walk_id, swing_id):
        page.check(f"#batch-motions input[value='{motion_id}']")
    page.fill("#retime-value", "2")
    sent = []
    page.on("request", lambda r: r.method == "POST" and r.url.endswith("/v1/jobs") and sent.append(r.post_data_json))
    with page.expect_response(re.compile(r"/v1/jobs/[^/]+/result$"), timeout=120_000) as result_response:
        page.click("#batch-button")
    page.wait_for_selector("#batch-result[data-state='done']")
    result = result_response.value.json()
    assert sent and sent[0]["operation"] == "batch" and sent[0]["params"]["operation"] == "retime"
    assert result["n_succeeded"] == 2

    names = {walk_id: walk_bvh.name, swing_id: "swing.bvh"}
    rows = page.eval_on_selector_all("#batch-outputs tbody tr", """rs => rs.map(r => ({
        id: r.dataset.outputId, output: r.querySelector('.output-name').textContent,
        input: r.querySelector('.input-name').textContent, text: r.innerText}))""")
    assert len(rows) == 2
    for row, item in zip(rows, result["items"]):
        report = item["result"]["report"]
        assert row["id"] == item["output_motion_id"]
        assert row["input"] == names[item["motion_id"]]
        # The server's name for the output, which it stored the output under.
        assert row["output"] == item["output_name"] == names[item["motion_id"]].removesuffix(".bvh") + "_retimed.bvh"
        assert f"{report['duration_out_s']:.2f} s · {report['n_frames_out']} frames at " in row["text"], row["text"]
        # What ran (report.path, e.g. "tile" where report.method says "lct"), and what was asked.
        assert f"ran {report['path']} ({report['method_requested']})" in row["text"], row["text"]
    assert page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth") <= 0
    assert page.eval_on_selector("#batch-panel", "e => e.scrollWidth - e.clientWidth") <= 0
    screenshot(page, "issue14-batch-phone")

    # The download is the stored output, under the listed name.
    with page.expect_download() as download:
        page.locator("#batch-outputs tbody tr").first.locator(".batch-download").click()
    assert download.value.suggested_filename == rows[0]["output"]
    got = parse_bvh(open(download.value.path(), encoding="utf-8").read())
    stored = httpx.get(f"{server}/v1/motions/{rows[0]['id']}").json()
    assert got.n_frames == len(stored["data"][0])
    # The picker lists the outputs by those names too.
    options = page.eval_on_selector_all("#stored-select option", "os => os.map(o => [o.value, o.textContent])")
    labels = dict(options)
    for row in rows:
        assert labels[row["id"]].startswith(row["output"])
    # "Show" loads an output into the page under its name.
    page.locator("#batch-outputs tbody tr").nth(1).locator(".batch-show").click()
    page.wait_for_selector(f"body[data-motion-id='{rows[1]['id']}'][data-state='ready']", timeout=60_000)
    assert page.inner_text("#motion-summary").startswith(rows[1]["output"])


def test_play_survives_a_frame_stamped_before_the_press(page, walk_bvh):
    """requestAnimationFrame's timestamp is when the frame began, which can be
    before the performance.now() read on Play; the clock must not step back
    (it did, to frame −1, and the player threw). Frames stamped 50 ms early
    make that happen on every run."""
    upload(page, walk_bvh)
    page.evaluate("() => { window.requestAnimationFrame = (cb) => setTimeout(() => cb(performance.now() - 50), 16); }")
    page.click("#play-button")
    page.wait_for_function("() => Number(document.getElementById('skeleton-input').dataset.frame) > 5", timeout=10_000)
    page.click("#play-button")
    assert page.get_attribute("body", "data-playing") == "false"
    assert page.console_errors == []


def test_no_select_overflows_its_card_on_a_phone(page, walk_bvh, screenshot):
    """A select is as wide as its longest option ("lct-coefficients (paper's
    coefficient path)" ran 26 px past the Retime card at 390 px): every select
    stays inside its card, and the page does not scroll sideways."""
    page.set_viewport_size(PHONE)
    upload(page, walk_bvh)
    got = page.evaluate("""() => [...document.querySelectorAll('select')]
        .filter(s => s.getClientRects().length)
        .map(s => {
            const card = s.closest('.panel') || s.closest('.controls') || document.body;
            const r = s.getBoundingClientRect(), c = card.getBoundingClientRect();
            const pad = parseFloat(getComputedStyle(card).paddingRight);
            return {id: s.id, right: r.right, cardInner: c.right - pad, left: r.left, cardLeft: c.left};
        })""")
    assert {g["id"] for g in got} >= {"retime-method", "channel-select", "lct-source"}
    over = [g for g in got if g["right"] > g["cardInner"] + 0.5 or g["left"] < g["cardLeft"] - 0.5]
    assert not over, f"selects past their card: {over}"
    assert page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth") <= 0
    screenshot(page, "issue14-selects-phone", full_page=False)



def test_a_job_is_followed_with_held_requests_not_a_polling_loop(page, walk_bvh):
    """The page asks GET /v1/jobs/{id} with Prefer: wait (RFC 7240): the server
    holds each answer until the job ends or a second passes, so a job is
    followed with about one request a second (it polled every 150 ms)."""
    import time

    upload(page, walk_bvh)
    polls = []
    page.on("response", lambda r: re.search(r"/v1/jobs/[^/]+$", r.url) and r.request.method == "GET"
            and polls.append((r.request.headers.get("prefer"), r.headers.get("preference-applied"),
                              r.json()["status"])))
    started = time.monotonic()
    _retime(page, "2")
    elapsed = time.monotonic() - started
    assert polls, "the job was followed"
    assert all(prefer == "wait=1" and applied == "wait=1" for prefer, applied, _ in polls), polls
    assert polls[-1][2] == "succeeded"
    # Each held answer comes back when the job ends or after the second: no more
    # requests than seconds, and one more for the one that saw the end.
    assert len(polls) <= elapsed + 1, (len(polls), elapsed)
    assert page.console_errors == []
