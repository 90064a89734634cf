// The Cadence page: pick or upload a motion, watch it, see its cycle,
// autocorrelation, LCT image and partials, retime it and download the result.
//
// Drawn plots set data-* attributes on their canvas (data-drawn, and what was
// drawn: the band's frames, the image size...) so a test, or a curious person
// with devtools, can check what the page believes it shows.

import * as api from "./api.js";
import { buildRig, allPoses } from "./fk.js";
import {
  COLORS, drawCurves, drawAutocorrelation, drawHeatmap,
  drawSkeleton, drawMessage, makeView, travelYaw, projectPoses, inkFraction,
} from "./plots.js";
import * as shapes from "./shapes.js";

const $ = (id) => document.getElementById(id);

const state = {
  id: null,
  summary: null,
  motion: null, // JSON motion form
  rig: null,
  poses: null,
  box: null,
  channel: null,
  cycles: null,
  lct: null,
  lctChannel: null,
  lctSource: "input",
  lctBlocks: new Map(), // channel → the input image's block length
  harmonics: null,
  harmonicsChannel: null,
  retimed: null, // {motion, report, poses, rig, box, params, job}
  time: 0, // seconds on the shared playback clock
  playing: false,
  lastTick: 0,
  generation: 0, // bumps on every new motion, so late answers for an old one are dropped
  factorRange: [0.25, 8], // the server's retime factor range; read from /openapi.json at start
  storedItems: new Map(), // id → the stored motion's summary (GET /v1/motions)
  outputNames: loadOutputNames(), // id → the name this page gave a batch output the store holds unnamed
};

// The names given to batch outputs outlive a reload (the newest 500, in this browser only).
function loadOutputNames() {
  try {
    return new Map(Object.entries(JSON.parse(localStorage.getItem("cadence.outputNames") || "{}")));
  } catch {
    return new Map();
  }
}

function rememberOutputName(id, name) {
  state.outputNames.delete(id);
  state.outputNames.set(id, name);
  const newest = [...state.outputNames].slice(-500);
  try {
    localStorage.setItem("cadence.outputNames", JSON.stringify(Object.fromEntries(newest)));
  } catch {
    // Storage full or refused: the names last until the page closes.
  }
}

// ---------------------------------------------------------------- messages

function showError(err, context) {
  const text = err instanceof api.ApiError ? err.message : `${err && err.message ? err.message : err}`;
  const box = document.createElement("div");
  box.className = "alert";
  const msg = document.createElement("span");
  msg.className = "alert-text";
  msg.textContent = context ? `${context}: ${text}` : text;
  const close = document.createElement("button");
  close.type = "button";
  close.textContent = "Dismiss";
  close.setAttribute("aria-label", "Dismiss this message");
  close.addEventListener("click", () => box.remove());
  box.append(msg, close);
  $("alerts").append(box);
  console.error(context || "error", err);
}

function clearErrors() {
  $("alerts").replaceChildren();
}

function setBusy(panelCanvasId, busy) {
  const panel = $(panelCanvasId).closest(".panel");
  if (panel) panel.setAttribute("aria-busy", busy ? "true" : "false");
}

// ---------------------------------------------------------------- stored motions

async function refreshStored(selectId) {
  const select = $("stored-select");
  let page;
  try {
    page = await api.listMotions();
  } catch (err) {
    showError(err, "Listing stored motions");
    return;
  }
  const items = shapes.listItems(page).map((item) =>
    item.name || !state.outputNames.has(item.id) ? item : { ...item, name: state.outputNames.get(item.id) });
  state.storedItems = new Map(items.map((item) => [item.id, item]));
  fillBatchMotions(items);
  select.replaceChildren();
  if (!items.length) {
    select.append(new Option("(no stored motions yet)", ""));
    return;
  }
  for (const item of items) {
    const opt = new Option(shapes.motionLabel(item), item.id);
    select.append(opt);
  }
  if (selectId) select.value = selectId;
}

// ---------------------------------------------------------------- batch

function fillBatchMotions(items) {
  const box = $("batch-motions");
  const checked = new Set([...box.querySelectorAll("input:checked")].map((c) => c.value));
  if (state.id) checked.add(state.id);
  for (const el of box.querySelectorAll(".batch-item")) el.remove();
  $("batch-empty").hidden = items.length > 0;
  items.forEach((item, i) => {
    const row = document.createElement("div");
    row.className = "row batch-item";
    const cb = Object.assign(document.createElement("input"), { type: "checkbox", id: `batch-m-${i}`, value: item.id });
    cb.checked = checked.has(item.id);
    cb.addEventListener("change", updateBatchButton);
    const label = Object.assign(document.createElement("label"), { htmlFor: cb.id, textContent: shapes.motionLabel(item) });
    row.append(cb, label);
    box.append(row);
  });
  updateBatchButton();
}

function updateBatchButton() {
  $("batch-button").disabled = !$("batch-motions").querySelector("input:checked");
}

async function runBatch(event) {
  event.preventDefault();
  const ids = [...$("batch-motions").querySelectorAll("input:checked")].map((c) => c.value);
  if (!ids.length) return;
  const { motion_id: _, ...params } = retimeParams();
  const bar = $("batch-progress");
  const status = $("batch-status");
  const button = $("batch-button");
  button.disabled = true;
  bar.value = 0;
  status.textContent = "submitting";
  $("batch-result").dataset.state = "running";
  try {
    const { job, result } = await api.submitJob("batch", { operation: "retime", motion_ids: ids, params }, {
      onProgress: (p, s) => {
        bar.value = p;
        status.textContent = `${s} ${(p * 100).toFixed(0)}%`;
      },
    });
    bar.value = 1;
    const rows = shapes.batchRows(result, state.storedItems, "retime");
    for (const r of rows) if (r.outputId && !state.storedItems.get(r.outputId)?.name) rememberOutputName(r.outputId, r.outputName);
    status.textContent = `${result.n_succeeded} of ${result.n_items} done` + (result.n_failed ? `, ${result.n_failed} failed` : "") +
      (job ? ` (job ${String(job.id || "").slice(0, 8)})` : "");
    showBatch(rows);
    await refreshStored($("stored-select").value);
  } catch (err) {
    status.textContent = "failed";
    $("batch-result").dataset.state = "failed";
    showError(err, "Batch");
  } finally {
    updateBatchButton();
  }
}

function showBatch(rows) {
  const tbody = $("batch-outputs").querySelector("tbody");
  tbody.replaceChildren(...rows.map((r) => {
    const tr = document.createElement("tr");
    tr.dataset.outputId = r.outputId || "";
    const cell = Object.assign(document.createElement("th"), { scope: "row" });
    const from = Object.assign(document.createElement("span"), { className: "input-name", textContent: r.inputName, title: r.inputId });
    const detail = document.createElement("span");
    detail.className = "output-detail";
    tr.append(cell);
    if (!(r.ok && r.outputId)) {
      const failed = Object.assign(document.createElement("span"), { className: "output-name warn", textContent: r.error || "no output" });
      detail.append("from ", from);
      cell.append(failed, detail);
      tr.append(document.createElement("td"));
      return tr;
    }
    const name = Object.assign(document.createElement("span"), { className: "output-name", textContent: r.outputName });
    name.title = `stored as ${r.outputId}`;
    const length = [r.durationS != null ? `${r.durationS.toFixed(2)} s` : "",
      r.nFrames != null ? `${r.nFrames} frames${r.fps != null ? ` at ${Number(r.fps.toPrecision(4))} fps` : ""}` : ""];
    // What ran (report.path), and the method asked when it is not the same word.
    const ran = r.path ? `ran ${r.path}${r.method && r.method !== r.path ? ` (${r.method})` : ""}` : r.method || "";
    detail.append("from ", from, ...[...length, ran].filter(Boolean).map((w) => ` · ${w}`));
    tr.dataset.path = r.path || "";
    tr.dataset.durationS = r.durationS != null ? String(r.durationS) : "";
    cell.append(name, detail);
    const actions = Object.assign(document.createElement("td"), { className: "actions" });
    const download = Object.assign(document.createElement("button"), { type: "button", textContent: "BVH", className: "batch-download" });
    download.setAttribute("aria-label", `Download ${r.outputName}`);
    download.addEventListener("click", () => downloadStored(r.outputId, r.outputName, download));
    const show = Object.assign(document.createElement("button"), { type: "button", textContent: "Show", className: "batch-show" });
    show.setAttribute("aria-label", `Show ${r.outputName} in the page`);
    show.addEventListener("click", () => {
      clearErrors();
      loadMotion(r.outputId, { id: r.outputId, name: r.outputName });
    });
    actions.append(download, show);
    tr.append(actions);
    return tr;
  }));
  $("batch-result").hidden = false;
  $("batch-result").dataset.state = "done";
}

async function downloadStored(id, name, button) {
  button.disabled = true;
  try {
    const text = await api.getText(`/v1/motions/${encodeURIComponent(id)}`, "application/x-bvh");
    saveBlob(new Blob([text], { type: "application/x-bvh" }), name);
  } catch (err) {
    showError(err, `Downloading ${name}`);
  } finally {
    button.disabled = false;
  }
}

// ---------------------------------------------------------------- loading a motion

async function loadMotion(id, summary) {
  const generation = ++state.generation;
  document.body.dataset.state = "loading";
  stop();
  state.id = id;
  state.retimed = null;
  state.cycles = state.lct = state.harmonics = null;
  state.lctBlocks = new Map();
  $("lct-source").value = "input";
  $("lct-source").disabled = true;
  $("retime-result").hidden = true;
  $("player-output").hidden = true;
  $("playback-warnings").hidden = true;
  $("report-link-row").hidden = true;
  for (const c of ["curves", "autocorrelation", "lct", "harmonics"]) {
    for (const key of Object.keys($(c).dataset)) delete $(c).dataset[key];
    drawMessage($(c), "loading…");
  }
  for (const c of ["cycle-summary", "lct-summary", "harmonics-summary"]) $(c).textContent = "";
  let motion;
  try {
    motion = await api.getMotion(id);
  } catch (err) {
    if (generation !== state.generation) return;
    document.body.dataset.state = "error";
    showError(err, `Loading motion ${id}`);
    state.motion = null;
    state.id = null;
    for (const b of ["retime-button", "play-button", "scrub", "channel-select"]) $(b).disabled = true;
    for (const c of ["skeleton-input", "curves", "autocorrelation", "lct", "harmonics"]) {
      drawMessage($(c), "Could not load this motion: see the message above");
    }
    return;
  }
  if (generation !== state.generation) return;
  state.motion = motion;
  state.summary = summary || null;
  state.time = 0;
  applyValueBounds();
  preparePlayback();
  fillChannels();
  $("motion-summary").textContent = shapes.summaryText(id, motion, summary);
  $("retime-button").disabled = false;
  $("play-button").disabled = false;
  $("scrub").disabled = false;
  $("channel-select").disabled = false;
  document.body.dataset.motionId = id;
  // The motion on show is in the batch by default (the person may untick it).
  for (const cb of $("batch-motions").querySelectorAll("input[type=checkbox]")) if (cb.value === id) cb.checked = true;
  updateBatchButton();
  drawAll();
  await analyse(generation);
  if (generation === state.generation) document.body.dataset.state = "ready";
}

function preparePlayback() {
  const m = state.motion;
  const nFrames = m.data.length ? m.data[0].length : 0;
  if (m.skeleton && m.skeleton.joints && m.skeleton.joints.length) {
    state.rig = buildRig(m.skeleton, m.channels);
    state.poses = allPoses(state.rig, m.data, nFrames);
  } else {
    state.rig = null;
    state.poses = null;
  }
  if (state.poses) $("up-axis").value = guessUp(state.rig, state.poses[0]);
  refitStage();
  updateScrub();
}

// Which axis is up: the one the root→head line runs along in the first frame
// (most files are Y-up; some exports are Z-up). The "Up" select overrides it.
function guessUp(rig, pose) {
  let head = rig.joints.findIndex((j) => /head/i.test(j.name));
  if (head < 0) {
    // No joint called head: the point farthest from the root.
    let far = 0;
    for (let i = 0; i < rig.nPoints; i++) {
      const d = Math.hypot(pose[3 * i] - pose[0], pose[3 * i + 1] - pose[1], pose[3 * i + 2] - pose[2]);
      if (d > far) {
        far = d;
        head = i;
      }
    }
  }
  if (head < 0) return "Y";
  const v = [0, 1, 2].map((k) => Math.abs(pose[3 * head + k] - pose[k]));
  return v[2] > v[1] && v[2] > v[0] ? "Z" : "Y";
}

function refitStage() {
  // One view and one scale for both players, so input and result compare.
  const up = $("up-axis").value;
  const project = makeView(up, travelYaw(state.poses, up));
  state.view = state.poses ? projectPoses(state.poses, project) : null;
  const r = state.retimed;
  if (r && r.poses) {
    r.view = projectPoses(r.poses, project);
    const a = state.view.box;
    const b = r.view.box;
    const box = {
      lo: [Math.min(a.lo[0], b.lo[0]), Math.min(a.lo[1], b.lo[1])],
      hi: [Math.max(a.hi[0], b.hi[0]), Math.max(a.hi[1], b.hi[1])],
    };
    state.view.box = box;
    r.view.box = box;
  }
}

// The channel to show first: a non-root rotation channel that moves a lot
// (a knee or an upper arm in a walk, like the paper's Fig. 11) and, once the
// cycles are known, one whose own cycle was found with confidence.
function defaultChannel(m, cycles = null) {
  const roots = new Set((m.skeleton ? m.skeleton.joints : []).filter((j) => j.parent == null).map((j) => j.name));
  const confidence = new Map(((cycles && cycles.per_channel) || []).map((c) => [c.name, c.period_frames > 0 ? c.confidence : 0]));
  let best = 0;
  let bestScore = -1;
  m.channels.forEach((name, i) => {
    const [joint, kind] = name.split(".");
    if (!kind || !kind.endsWith("rotation") || roots.has(joint)) return;
    const y = shapes.unwrapDegrees(m.data[i]);
    let mean = 0;
    for (const v of y) mean += v;
    mean /= y.length || 1;
    let s = 0;
    for (const v of y) s += (v - mean) * (v - mean);
    const spread = Math.sqrt(s / (y.length || 1));
    const score = cycles ? spread * (confidence.get(name) || 0) ** 2 : spread;
    if (score > bestScore) {
      bestScore = score;
      best = i;
    }
  });
  return m.channels[best];
}

function fillChannels() {
  const select = $("channel-select");
  select.replaceChildren(...state.motion.channels.map((c) => new Option(c, c)));
  state.channel = defaultChannel(state.motion);
  select.value = state.channel;
}

// ---------------------------------------------------------------- analysis

// Cycles first: they pick the channel to show (unless the person already
// chose one), and the LCT and the partials are asked for that channel.
async function analyse(generation) {
  state.userChannel = false;
  state.cyclesDone = runCycles(generation);
  await state.cyclesDone;
  if (generation !== state.generation) return;
  if (!state.userChannel && state.cycles) {
    const better = defaultChannel(state.motion, state.cycles);
    if (better !== state.channel) {
      state.channel = better;
      $("channel-select").value = better;
      drawCurvePlot();
      drawAcf();
    }
  }
  await Promise.allSettled([runLct(generation), runHarmonics(generation)]);
}

async function runCycles(generation) {
  setBusy("autocorrelation", true);
  try {
    const result = await api.analyse("cycles", { motion_id: state.id });
    if (generation !== state.generation) return;
    state.cycles = result;
    drawCurvePlot();
    drawAcf();
  } catch (err) {
    if (generation === state.generation) {
      showError(err, "Cycle detection");
      drawMessage($("autocorrelation"), "Cycle detection failed: see the message above");
      $("cycle-summary").textContent = "No cycle band: the cycle detection failed (see the message above).";
    }
  } finally {
    setBusy("autocorrelation", false);
  }
}

// The LCT's block is one fundamental cycle (the server's default). When the
// whole skeleton has no clear fundamental, the server refuses that default;
// then the block is this channel's own period, and the page says so.
async function inputLct(channel) {
  try {
    return { result: await api.analyse("lct", shapes.lctRequest(state.id, channel)), note: "" };
  } catch (err) {
    if (!(err instanceof api.ApiError) || err.status !== 422 || !/block_length/.test(JSON.stringify(err.problem))) throw err;
    await state.cyclesDone;
    const own = state.cycles && (state.cycles.per_channel || []).find((c) => c.name === channel);
    if (!own || !(own.period_frames >= 2)) throw err;
    const block = Math.round(own.period_frames);
    return {
      result: await api.analyse("lct", { ...shapes.lctRequest(state.id, channel), block_length: block }),
      note: ` No whole-skeleton fundamental, so the block is this channel's own period (${block} frames).`,
    };
  }
}

// The retimed result's image uses the input's block length, so the two
// pictures compare directly: the dilated time axis of the paper's Fig. 5.
async function retimedLct(channel) {
  let block = state.lctBlocks.get(channel);
  if (block == null) {
    block = (await inputLct(channel)).result.block_length;
    state.lctBlocks.set(channel, block);
  }
  const m = state.retimed.motion;
  const row = m.channels.indexOf(channel);
  const motion = { fps: m.fps, frame_time: m.frame_time, channels: [channel], data: [m.data[row]] };
  return {
    result: await api.analyse("lct", { motion, block_length: block }),
    note: ` The retimed result, analysed with the input's block (${block} frames) so the two images compare.`,
  };
}

async function runLct(generation) {
  const channel = state.channel;
  const source = state.retimed ? $("lct-source").value : "input";
  setBusy("lct", true);
  try {
    const { result, note } = source === "retimed" ? await retimedLct(channel) : await inputLct(channel);
    if (generation !== state.generation || channel !== state.channel) return;
    if (source === "input") state.lctBlocks.set(channel, result.block_length);
    state.lct = result;
    state.lctChannel = channel;
    state.lctSource = source;
    state.lctNote = note;
    drawLct();
  } catch (err) {
    if (generation === state.generation) {
      showError(err, source === "retimed" ? "LCT of the retimed result" : "LCT");
      drawMessage($("lct"), "LCT failed: see the message above");
    }
  } finally {
    setBusy("lct", false);
  }
}

async function runHarmonics(generation) {
  const channel = state.channel;
  setBusy("harmonics", true);
  try {
    const result = await api.analyse("harmonics", shapes.harmonicsRequest(state.id, channel));
    if (generation !== state.generation || channel !== state.channel) return;
    state.harmonics = result;
    state.harmonicsChannel = channel;
    drawHarmonics();
  } catch (err) {
    if (generation === state.generation) {
      showError(err, "Harmonic analysis");
      drawMessage($("harmonics"), "Harmonic analysis failed: see the message above");
    }
  } finally {
    setBusy("harmonics", false);
  }
}

// ---------------------------------------------------------------- drawing

function channelSeries(m, channel, color, label, dash) {
  const i = m.channels.indexOf(channel);
  if (i < 0) return null;
  const dt = m.frame_time || 1 / m.fps;
  const y = shapes.unwrapDegrees(m.data[i], channel);
  const x = y.map((_, f) => f * dt);
  return { x, y, color, label, dash };
}

function drawCurvePlot() {
  const canvas = $("curves");
  const m = state.motion;
  if (!m) return;
  const series = [channelSeries(m, state.channel, COLORS.input, "input")];
  if (state.retimed) {
    const s = channelSeries(state.retimed.motion, state.channel, COLORS.output, "retimed", [6, 3]);
    if (s) series.push(s);
  }
  const bands = [];
  const dt = m.frame_time || 1 / m.fps;
  const cycle = state.cycles ? shapes.cycleFor(state.cycles, state.channel) : null;
  const nFrames = m.data[0].length;
  if (cycle && Number.isFinite(cycle.periodFrames) && cycle.periodFrames > 0) {
    const i = m.channels.indexOf(state.channel);
    const start = shapes.bandStart(shapes.unwrapDegrees(m.data[i]), cycle.periodFrames, cycle.startFrame);
    const end = Math.min(nFrames - 1, start + cycle.periodFrames);
    bands.push({ x0: start * dt, x1: end * dt, label: `${cycle.source === "channel" ? "channel cycle" : "cycle"} ${cycle.periodFrames.toFixed(1)} frames` });
    canvas.dataset.bandStartFrame = String(start);
    canvas.dataset.bandEndFrame = String(Number(end.toFixed(3)));
    canvas.dataset.periodFrames = String(cycle.periodFrames);
    canvas.dataset.cycleSource = cycle.source;
    $("cycle-summary").textContent = shapes.cycleText(cycle, dt);
  } else {
    delete canvas.dataset.bandStartFrame;
    delete canvas.dataset.bandEndFrame;
    delete canvas.dataset.periodFrames;
    $("cycle-summary").textContent = state.cycles ? "No cycle detected for this channel." : "";
  }
  const placed = drawCurves(canvas, {
    series,
    bands,
    cursor: state.time % (nFrames * dt),
    xLabel: "time (s)",
    yLabel: shapes.unitOf(state.channel),
  });
  canvas.dataset.drawn = "true";
  canvas.dataset.channel = state.channel;
  canvas.dataset.series = String(series.length);
  canvas.setAttribute("aria-label", `${state.channel} over ${(nFrames * dt).toFixed(2)} s` +
    (bands.length ? `; grey band: one cycle from ${bands[0].x0.toFixed(2)} s to ${bands[0].x1.toFixed(2)} s` : "") +
    (series.length > 1 ? "; dashed: the retimed result" : ""));
  canvas.dataset.plotBox = boxText(placed.plot);
  canvas.dataset.legendBox = boxText(placed.legend);
  if (placed.bands.length) canvas.dataset.bandPx = placed.bands[0].map((v) => v.toFixed(1)).join(" ");
  else delete canvas.dataset.bandPx;
  canvas.dataset.ink = inkFraction(canvas).toFixed(3);
}

// "left top width height" in CSS pixels, for a data-* attribute.
function boxText(b) {
  return [b.left, b.top, b.width, b.height].map((v) => v.toFixed(1)).join(" ");
}

function drawAcf() {
  const canvas = $("autocorrelation");
  if (!state.cycles) return;
  const acf = shapes.autocorrelationFor(state.cycles, state.channel);
  if (!acf) {
    delete canvas.dataset.drawn;
    return;
  }
  drawAutocorrelation(canvas, { ...acf, xLabel: "lag (frames)" });
  canvas.dataset.drawn = "true";
  canvas.dataset.nLags = String(acf.lags.length);
  canvas.dataset.ink = inkFraction(canvas).toFixed(3);
}

function drawLct() {
  const canvas = $("lct");
  if (!state.lct) return;
  const img = shapes.lctImage(state.lct, state.lctChannel, state.lctSource === "retimed" ? null : state.motion);
  if (!img) {
    delete canvas.dataset.drawn;
    $("lct-summary").textContent = "The LCT answer holds no image for this channel.";
    return;
  }
  const info = drawHeatmap(canvas, img);
  canvas.dataset.plotBox = boxText(info.plot);
  canvas.dataset.tEnd = String(info.tEnd);
  canvas.dataset.blockPx = info.blockPx.map(([a, b]) => `${a.toFixed(1)}-${b.toFixed(1)}`).join(" ");
  canvas.dataset.endBlock = String(info.endBlock);
  canvas.dataset.padFrames = img.padFrames == null ? "" : String(img.padFrames);
  canvas.dataset.drawn = "true";
  canvas.dataset.blocks = String(info.nT);
  canvas.dataset.bins = String(info.nF);
  canvas.dataset.binsShown = String(info.nShown);
  canvas.dataset.channel = state.lctChannel;
  canvas.dataset.source = state.lctSource;
  canvas.dataset.ink = inkFraction(canvas).toFixed(3);
  $("lct-summary").textContent =
    `${state.lctChannel}: ${info.nT} blocks × ${info.nF} frequencies (showing 0–${info.fShown.toFixed(1)} Hz, 99.9% of the energy)` +
    (img.blockFrames ? `, block ${img.blockFrames} frames` : "") + ". Log magnitude, 60 dB range." +
    (info.endBlock >= 0 ? ` Time runs to the clip's end (${info.tEnd.toFixed(2)} s); hatched: the last block, ` +
      `${img.blockFrames - img.padFrames} of its ${img.blockFrames} frames in the clip (the ${img.padFrames} mirror-padded ones past the end are not drawn), ` +
      "left out of the colour scale." : "") +
    (state.lctNote || "");
}

const PARTIAL_COLORS = ["#c2410c", "#1f5fa8", "#15803d", "#7e22ce", "#a16207", "#0e7490", "#be185d", "#4d7c0f"];

function drawHarmonics() {
  const canvas = $("harmonics");
  if (!state.harmonics) return;
  const h = shapes.partialsFor(state.harmonics, state.harmonicsChannel);
  if (!h || !h.partials.length) {
    delete canvas.dataset.drawn;
    drawMessage(canvas, "no partials in the answer for this channel");
    $("harmonics-summary").textContent = "The harmonics answer holds no partials for this channel.";
    return;
  }
  // a_k(t): the variable amplitudes of eq. (2), one line per partial.
  const series = h.partials.map((p, i) => ({
    x: h.times,
    y: p.amplitude,
    color: PARTIAL_COLORS[i % PARTIAL_COLORS.length],
    label: `k=${p.k}${p.frequency != null ? ` · ${p.frequency.toFixed(2)} Hz` : ""}`,
    width: i === 0 ? 2.2 : 1.4,
  }));
  const placed = drawCurves(canvas, { series, xLabel: "time (s)", yLabel: `a_k(t), ${h.unit}` });
  canvas.dataset.plotBox = boxText(placed.plot);
  canvas.dataset.legendBox = boxText(placed.legend);
  canvas.dataset.drawn = "true";
  canvas.dataset.partials = String(h.partials.length);
  canvas.dataset.channel = state.harmonicsChannel;
  canvas.dataset.ink = inkFraction(canvas).toFixed(3);
  const ev = h.explainedVariance;
  $("harmonics-summary").textContent =
    `${state.harmonicsChannel}${h.name !== state.harmonicsChannel ? ` (pose signal ${h.name})` : ""}: ${h.partials.length} partials` +
    (ev != null ? ` explain ${(ev * 100).toFixed(1)}% of the detrended variance` : "") +
    (h.noiseRms != null ? `; noise (motion texture) RMS ${h.noiseRms.toPrecision(3)}` : "") + ".";
}

function drawPlayers() {
  const m = state.motion;
  if (!m) return;
  const dt = m.frame_time || 1 / m.fps;
  const n = m.data[0].length;
  const canvas = $("skeleton-input");
  const frame = Math.min(n - 1, Math.floor((state.time % (n * dt)) / dt + 1e-6));
  if (state.rig) {
    drawSkeleton(canvas, {
      rig: state.rig, frame: state.view.frames[frame], box: state.view.box,
      color: COLORS.input, label: `frame ${frame + 1} / ${n}`,
    });
    canvas.dataset.frame = String(frame);
    canvas.dataset.drawn = "true";
  } else {
    drawMessage(canvas, "This motion has no skeleton to draw.");
  }
  const r = state.retimed;
  if (r && r.poses) {
    const rdt = r.motion.frame_time || 1 / r.motion.fps;
    const rn = r.motion.data[0].length;
    const rf = Math.min(rn - 1, Math.floor((state.time % (rn * rdt)) / rdt + 1e-6));
    const out = $("skeleton-output");
    drawSkeleton(out, {
      rig: r.rig, frame: r.view.frames[rf], box: r.view.box,
      color: COLORS.output, label: `frame ${rf + 1} / ${rn}`,
    });
    out.dataset.frame = String(rf);
    out.dataset.drawn = "true";
  }
  $("time-readout").value = `${state.time.toFixed(2)} s`;
  $("time-readout").textContent = `${state.time.toFixed(2)} s`;
}

function drawAll() {
  drawPlayers();
  drawCurvePlot();
  drawAcf();
  drawLct();
  drawHarmonics();
}

// ---------------------------------------------------------------- playback

function clockSpan() {
  // The shared clock runs over the longer clip; the shorter one loops.
  const m = state.motion;
  const spans = [m.data[0].length * (m.frame_time || 1 / m.fps)];
  if (state.retimed) spans.push(state.retimed.motion.data[0].length * (state.retimed.motion.frame_time || 1 / state.retimed.motion.fps));
  return Math.max(...spans);
}

function clockStep() {
  const m = state.motion;
  return m.frame_time || 1 / m.fps;
}

function updateScrub() {
  const scrub = $("scrub");
  const steps = Math.max(0, Math.round(clockSpan() / clockStep()) - 1);
  scrub.max = String(steps);
  scrub.value = String(Math.min(steps, Math.round(state.time / clockStep())));
  scrub.setAttribute("aria-valuetext", `${state.time.toFixed(2)} seconds`);
}

function tick(now) {
  if (!state.playing) return;
  // A frame's timestamp is when the frame began, which can be a little before
  // the performance.now() taken on Play: never step the clock backwards
  // (a negative time was frame −1, and the player threw).
  const elapsed = Math.max(0, (now - state.lastTick) / 1000);
  state.lastTick = now;
  state.time = (state.time + elapsed) % clockSpan();
  updateScrub();
  drawPlayers();
  drawCursorOnly();
  requestAnimationFrame(tick);
}

let cursorPending = false;
function drawCursorOnly() {
  // Redrawing the curve plot each frame is cheap enough at a few hundred
  // points; throttle it to every other animation frame anyway.
  if (cursorPending) return;
  cursorPending = true;
  setTimeout(() => {
    cursorPending = false;
    drawCurvePlot();
  }, 60);
}

function play() {
  if (!state.motion || state.playing) return;
  state.playing = true;
  state.lastTick = performance.now();
  $("play-button").textContent = "Pause";
  $("play-button").setAttribute("aria-pressed", "true");
  document.body.dataset.playing = "true";
  requestAnimationFrame(tick);
}

function stop() {
  if (state.playing && state.motion) {
    // Pause on a whole frame, so the readout, the scrub and the figure agree.
    state.time = Math.floor(state.time / clockStep() + 1e-6) * clockStep();
    updateScrub();
  }
  state.playing = false;
  $("play-button").textContent = "Play";
  $("play-button").setAttribute("aria-pressed", "false");
  document.body.dataset.playing = "false";
}

function toggle() {
  if (state.playing) stop();
  else play();
}

function stepFrames(n) {
  if (!state.motion) return;
  stop();
  const span = clockSpan();
  state.time = (((state.time + n * clockStep()) % span) + span) % span;
  updateScrub();
  drawPlayers();
  drawCurvePlot();
}

// ---------------------------------------------------------------- retime

function retimeParams() {
  const by = document.querySelector('input[name="by"]:checked').value;
  const value = Number($("retime-value").value);
  const params = { motion_id: state.id, method: $("retime-method").value, loop: $("retime-loop").checked };
  params[by] = value;
  return params;
}

async function runRetime(event) {
  event.preventDefault();
  if (!state.id) return;
  const params = retimeParams();
  const value = params.factor ?? params.duration_s;
  if (!Number.isFinite(value) || value <= 0) {
    showError(new Error(`${params.factor != null ? "the factor" : "the duration"} must be a number > 0, got ${$("retime-value").value || "nothing"}`), "Retime");
    return;
  }
  const generation = state.generation;
  const button = $("retime-button");
  const bar = $("job-progress");
  const status = $("job-status");
  button.disabled = true;
  bar.value = 0;
  status.textContent = "submitting";
  $("retime-result").dataset.state = "running";
  try {
    const { job, result } = await api.runJob("retime", params, {
      onProgress: (p, s) => {
        bar.value = p;
        status.textContent = `${s} ${(p * 100).toFixed(0)}%`;
      },
    });
    if (generation !== state.generation) return;
    bar.value = 1;
    status.textContent = job ? `succeeded (job ${String(job.job_id || job.id || "").slice(0, 8)})` : "succeeded";
    showRetimed(result, params, job);
  } catch (err) {
    status.textContent = "failed";
    $("retime-result").dataset.state = "failed";
    showError(err, "Retime");
  } finally {
    button.disabled = false;
  }
}

function showRetimed(result, params, job) {
  const motion = { ...result.motion };
  if (!motion.skeleton && state.motion.skeleton) motion.skeleton = state.motion.skeleton;
  const r = { motion, report: result.report || {}, params, job };
  if (motion.skeleton) {
    r.rig = buildRig(motion.skeleton, motion.channels);
    r.poses = allPoses(r.rig, motion.data, motion.data[0].length);
  }
  state.retimed = r;
  refitStage();
  $("player-output").hidden = !r.poses;
  renderReport(r.report, motion);
  $("retime-result").hidden = false;
  $("retime-result").dataset.state = "done";
  $("lct-source").disabled = false;
  if ($("lct-source").value === "retimed") runLct(state.generation);
  $("retime-result").dataset.nFrames = String(motion.data[0].length);
  updateScrub();
  drawPlayers();
  drawCurvePlot();
  showPlayback();
}

// The Retime button sits below the plots (on a phone, a screen or more below
// the players): bring the result's player into view, so the person sees what
// they asked for; the report stays one "Quality report" link away.
function showPlayback() {
  const reduce = window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)").matches;
  document.querySelector(".playback-panel").scrollIntoView({ block: "nearest", behavior: reduce ? "auto" : "smooth" });
}

function tableRows(tbody, rows) {
  tbody.replaceChildren(
    ...rows.map((cells) => {
      const tr = document.createElement("tr");
      cells.forEach((cell, i) => {
        const el = document.createElement(i === 0 ? "th" : "td");
        if (i === 0) el.scope = "row";
        const c = typeof cell === "object" && cell !== null ? cell : { text: cell };
        el.textContent = c.text;
        if (c.title) el.title = c.title;
        if (c.warn) el.className = "warn";
        if (c.span) el.colSpan = c.span;
        tr.append(el);
      });
      return tr;
    }),
  );
}

function renderReport(report, motion) {
  const nOut = motion.data[0].length;
  const dtOut = motion.frame_time || 1 / motion.fps;
  tableRows($("retime-report").querySelector("tbody"), shapes.reportSummary(report, nOut, dtOut));
  tableRows($("retime-quality").querySelector("tbody"), shapes.qualityRows(report.quality || {}));
  $("retime-quality").hidden = !report.quality;
  // What the report warns about is shown under the players too: that is where
  // a person looks after a retime (steps slow down, feet slide...).
  const warnings = shapes.reportWarnings(report);
  $("playback-warnings").replaceChildren(...warnings.map((w) => Object.assign(document.createElement("li"), { textContent: w })));
  $("playback-warnings").hidden = !warnings.length;
  $("report-link-row").hidden = false;
}

function saveBlob(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

function baseName() {
  // A stored motion picked by id (the list, ?motion=) is named by its stored summary's name.
  const stored = state.id ? state.storedItems.get(state.id) : undefined;
  const name = (state.summary && (state.summary.name || state.summary.filename)) || (stored && stored.name)
    || state.id || "motion";
  return String(name).replace(/\.bvh$/i, "").replace(/[^\w.-]+/g, "_");
}

async function downloadBvh() {
  const r = state.retimed;
  if (!r) return;
  const button = $("download-bvh");
  button.disabled = true;
  try {
    const text = await shapes.retimedBvh(api, r);
    saveBlob(new Blob([text], { type: "application/x-bvh" }), `${baseName()}_retimed.bvh`);
  } catch (err) {
    showError(err, "Downloading the BVH");
  } finally {
    button.disabled = false;
  }
}

function downloadJson() {
  const r = state.retimed;
  if (!r) return;
  const body = JSON.stringify({ motion: r.motion, report: r.report });
  saveBlob(new Blob([body], { type: "application/json" }), `${baseName()}_retimed.json`);
}

// ---------------------------------------------------------------- wiring

async function onUpload(event) {
  event.preventDefault();
  const file = $("bvh-file").files[0];
  if (!file) {
    showError(new Error("choose a .bvh file first"), "Upload");
    return;
  }
  const button = $("upload-button");
  button.disabled = true;
  document.body.dataset.state = "uploading";
  try {
    const summary = await api.uploadMotion(file);
    summary.name = summary.name || file.name;
    clearErrors();
    await refreshStored(summary.id);
    await loadMotion(summary.id, summary);
  } catch (err) {
    document.body.dataset.state = "error";
    showError(err, `Uploading ${file.name}`);
  } finally {
    button.disabled = false;
  }
}

async function onPickStored(event) {
  event.preventDefault();
  const id = $("stored-select").value;
  if (!id) {
    showError(new Error("there is no stored motion to load; upload one first"), "Load");
    return;
  }
  clearErrors();
  await loadMotion(id, state.storedItems.get(id) || { id });
}

function onChannel() {
  state.channel = $("channel-select").value;
  state.userChannel = true;
  drawCurvePlot();
  drawAcf();
  // The LCT and the partials are per channel: ask again for the new one.
  const generation = state.generation;
  runLct(generation);
  runHarmonics(generation);
}

function onKey(event) {
  const t = event.target;
  const tag = t && t.tagName;
  const typing = tag === "TEXTAREA" || tag === "SELECT" || (tag === "INPUT" && !["range", "checkbox", "radio"].includes(t.type));
  if (typing || event.ctrlKey || event.metaKey || event.altKey) return;
  if (event.key === " " || event.code === "Space") {
    // Buttons and checkboxes keep their own Space; elsewhere Space is play/pause.
    if (tag === "BUTTON" || (tag === "INPUT" && t.type !== "range")) return;
    event.preventDefault();
    toggle();
  } else if ((event.key === "ArrowRight" || event.key === "ArrowLeft") && tag !== "INPUT") {
    event.preventDefault();
    stepFrames(event.key === "ArrowRight" ? 1 : -1);
  }
}

function onScrub() {
  stop();
  state.time = Number($("scrub").value) * clockStep();
  $("scrub").setAttribute("aria-valuetext", `${state.time.toFixed(2)} seconds`);
  drawPlayers();
  drawCurvePlot();
}

function onBy() {
  const byFactor = $("by-factor").checked;
  $("retime-value-label").textContent = byFactor ? "Factor" : "Duration (s)";
  if (state.motion) {
    const d = state.motion.data[0].length * (state.motion.frame_time || 1 / state.motion.fps);
    const v = Number($("retime-value").value) || 2;
    $("retime-value").value = byFactor ? (v / d).toPrecision(3) : (v * d).toPrecision(3);
  }
  applyValueBounds();
}

// The value input's min/max are the server's factor range (its contract), or
// that range times the motion's duration when the target is a duration, so the
// browser refuses what the server would answer 422 to.
function applyValueBounds() {
  const [lo, hi] = state.factorRange;
  const input = $("retime-value");
  let scale = 1;
  if (!$("by-factor").checked) {
    if (!state.motion) {
      input.removeAttribute("min");
      input.removeAttribute("max");
      return;
    }
    scale = state.motion.data[0].length * (state.motion.frame_time || 1 / state.motion.fps);
  }
  // A loop is built of whole cycles and may be shorter than the open range's
  // minimum (the server answers a loop whose cycles lose their pace with a 422).
  if ($("retime-loop").checked) input.removeAttribute("min");
  else input.min = String(Number((lo * scale).toPrecision(6)));
  input.max = String(Number((hi * scale).toPrecision(6)));
}

async function loadFactorRange() {
  try {
    const range = await api.factorRange();
    if (range) state.factorRange = range;
  } catch {
    return; // the page still works with the default range
  }
  applyValueBounds();
  $("retime-value").dataset.rangeFrom = "contract";
}

function init() {
  $("upload-form").addEventListener("submit", onUpload);
  $("stored-form").addEventListener("submit", onPickStored);
  $("refresh-button").addEventListener("click", () => refreshStored($("stored-select").value));
  $("play-button").addEventListener("click", toggle);
  $("scrub").addEventListener("input", onScrub);
  $("channel-select").addEventListener("change", onChannel);
  $("up-axis").addEventListener("change", () => {
    refitStage();
    drawPlayers();
  });
  $("retime-form").addEventListener("submit", runRetime);
  $("batch-form").addEventListener("submit", runBatch);
  $("batch-refresh").addEventListener("click", () => refreshStored($("stored-select").value));
  $("lct-source").addEventListener("change", () => runLct(state.generation));
  $("by-factor").addEventListener("change", onBy);
  $("by-duration").addEventListener("change", onBy);
  $("retime-loop").addEventListener("change", applyValueBounds);
  $("download-bvh").addEventListener("click", downloadBvh);
  $("download-json").addEventListener("click", downloadJson);
  document.addEventListener("keydown", onKey);
  let resizeTimer = null;
  new ResizeObserver(() => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => state.motion && drawAll(), 80);
  }).observe($("main"));
  window.addEventListener("error", (e) => showError(e.error || e.message, "Page error"));
  window.addEventListener("unhandledrejection", (e) => showError(e.reason, "Page error"));
  for (const id of ["skeleton-input", "curves", "autocorrelation", "lct", "harmonics"]) {
    drawMessage($(id), "Upload a BVH file or pick a stored motion");
  }
  refreshStored();
  loadFactorRange();
  const wanted = new URLSearchParams(location.search).get("motion");
  if (wanted) loadMotion(wanted, { id: wanted });
  document.body.dataset.ready = "true";
}

init();
