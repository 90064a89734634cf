// What the page reads out of each API answer, in one place. The answers are
// the motioncore results' to_dict() forms as the service returns them (see
// motioncore/cycles.py, lct.py, harmonics.py, retime.py and service/schemas.py);
// when a field is missing the readers return null and the page says so in a
// visible message instead of drawing something made up.

// --- motions ---------------------------------------------------------------

export function listItems(page) {
  if (Array.isArray(page)) return page;
  if (!page || typeof page !== "object") return [];
  return page.items || page.motions || page.data || [];
}

export function motionLabel(item) {
  const name = item.name || item.filename || item.id.slice(0, 12);
  const frames = item.n_frames != null ? `${item.n_frames} frames` : "";
  const fps = item.fps ? `${Number(item.fps).toFixed(0)} fps` : "";
  return [name, [frames, fps].filter(Boolean).join(", ")].filter(Boolean).join(" — ");
}

// The file stem of a motion's name ("walk.bvh" → "walk"), else its id.
export function motionStem(item) {
  const name = (item && (item.name || item.filename)) || "";
  const stem = String(name).replace(/\.bvh$/i, "");
  return stem || String((item && item.id) || "motion").slice(0, 12);
}

// What a batch output is called: its input's stem and the operation, as a
// BVH file name ("walk.bvh" retimed → "walk_retimed.bvh"), as the service
// names a batch output (its output_name); for an input stored without a name,
// the page names it after the input's id.
export function batchOutputName(inputItem, operation = "retime") {
  const done = { retime: "retimed", filter: "filtered" }[operation] || operation;
  return `${motionStem(inputItem)}_${done}.bvh`;
}

// One row per batch item (service/jobs/runner.py's batch result):
// {inputId, inputName, ok, outputId, outputName, nFrames, durationS, fps, path, method, error}.
// The output's length is the stored output's: at its own frame rate when the
// batch asked one (the item's frame_rate block), else the report's. `path` is
// what ran (report.path: "tile", "overlap-add", ...), `method` what was asked.
export function batchRows(result, itemsById, operation = "retime") {
  return ((result && result.items) || []).map((it) => {
    const input = itemsById.get(it.motion_id) || { id: it.motion_id };
    const report = (it.result && it.result.report) || {};
    const rate = (it.result && it.result.frame_rate) || null;
    return {
      inputId: it.motion_id,
      inputName: input.name || input.filename || `unnamed ${String(it.motion_id).slice(0, 12)}`,
      ok: it.ok !== false,
      outputId: it.output_motion_id || null,
      outputName: it.output_name || batchOutputName(input, operation),
      nFrames: rate ? rate.n_frames : report.n_frames_out ?? null,
      durationS: rate ? rate.duration_s : report.duration_out_s ?? null,
      fps: rate ? rate.fps : report.fps ?? null,
      path: report.path || null,
      method: report.method_requested || report.method || null,
      error: it.ok === false ? (it.error && (it.error.detail || it.error.title)) || "failed" : null,
    };
  });
}

export function summaryText(id, motion, summary) {
  const n = motion.data.length ? motion.data[0].length : 0;
  const dt = motion.frame_time || 1 / motion.fps;
  const joints = motion.skeleton && motion.skeleton.joints ? motion.skeleton.joints.length : 0;
  const name = summary && (summary.name || summary.filename);
  return `${name ? name + " · " : ""}${n} frames at ${(1 / dt).toFixed(2)} fps (${(n * dt).toFixed(2)} s), ` +
    `${motion.channels.length} channels, ${joints} joints · id ${String(id).slice(0, 12)}`;
}

// Rotation channels can wrap at ±180°; plot them continuous, as the core
// analyses them (motioncore.rotations unwraps before measuring).
export function unwrapDegrees(values, channel = "") {
  if (channel && !channel.endsWith("rotation")) return Array.from(values);
  const out = new Array(values.length);
  let shift = 0;
  for (let i = 0; i < values.length; i++) {
    if (i > 0) {
      const d = values[i] - values[i - 1];
      if (d > 180) shift -= 360;
      else if (d < -180) shift += 360;
    }
    out[i] = values[i] + shift;
  }
  return out;
}

export function unitOf(channel) {
  if (channel.endsWith("rotation")) return "degrees";
  if (channel.endsWith("position")) return "position (file units)";
  return "";
}

// --- cycles ----------------------------------------------------------------

// The band shows the motion's fundamental (group "all"), the cycle the
// retiming works with; the channel's own period is reported beside it.
export function cycleFor(cycles, channel) {
  const own = (cycles.per_channel || []).find((c) => c.name === channel) || null;
  let period = cycles.period_frames;
  let confidence = cycles.confidence;
  let source = "fundamental";
  if (!(period > 0) && own && own.period_frames > 0) {
    period = own.period_frames;
    confidence = own.confidence;
    source = "channel";
  }
  if (!(period > 0)) return null;
  return {
    periodFrames: Number(period),
    periodS: cycles.period_s,
    confidence: Number(confidence),
    isCyclic: cycles.is_cyclic,
    own,
    source,
    startFrame: cycles.start_frame != null ? cycles.start_frame : null,
  };
}

export function cycleText(cycle, dt) {
  const own = cycle.own;
  if (cycle.source === "channel") {
    return `No clear whole-skeleton fundamental in this clip; the band is this channel's own cycle: ` +
      `${cycle.periodFrames.toFixed(1)} frames (${(cycle.periodFrames * dt).toFixed(3)} s), confidence ${cycle.confidence.toFixed(2)}.`;
  }
  let text = `Fundamental cycle: ${cycle.periodFrames.toFixed(1)} frames (${(cycle.periodFrames * dt).toFixed(3)} s), ` +
    `confidence ${cycle.confidence.toFixed(2)}${cycle.isCyclic === false ? " — not clearly cyclic" : ""}.`;
  if (own && own.period_frames > 0) {
    text += ` This channel alone: ${own.period_frames.toFixed(1)} frames, confidence ${own.confidence.toFixed(2)}.`;
  }
  return text;
}

// Where to put the band: at the first maximum of the curve, so the band runs
// from one peak to the next like the paper's grey rectangles; the server's
// start frame wins when it sends one.
export function bandStart(values, periodFrames, startFrame) {
  const n = values.length;
  if (startFrame != null && startFrame >= 0 && startFrame + periodFrames <= n) return startFrame;
  const limit = Math.max(1, Math.min(n - Math.ceil(periodFrames), Math.ceil(periodFrames)));
  let best = 0;
  for (let i = 1; i < limit; i++) if (values[i] > values[best]) best = i;
  return best;
}

export function autocorrelationFor(cycles) {
  const values = cycles.autocorrelation || cycles.values;
  if (!Array.isArray(values) || !values.length) return null;
  const lags = cycles.lags_frames || cycles.lags || values.map((_, i) => i);
  return { lags, values, period: cycles.period_frames };
}

// --- LCT -------------------------------------------------------------------

export function lctRequest(motionId, channel) {
  return { motion_id: motionId, channels: [channel] };
}

// coefficients: (n_channels, n_blocks, n_freq), or (n_blocks, n_freq) for one channel.
export function lctImage(lct, channel, motion) {
  let coeff = lct.coefficients;
  if (!Array.isArray(coeff) || !coeff.length) return null;
  if (Array.isArray(coeff[0]) && Array.isArray(coeff[0][0])) {
    const names = lct.channels || (motion ? motion.channels : null);
    let row = names ? names.indexOf(channel) : -1;
    if (row < 0) row = coeff.length === 1 ? 0 : -1;
    if (row < 0) return null;
    coeff = coeff[row];
  }
  const times = lct.block_times_s || coeff.map((_, i) => i);
  const freqs = lct.frequencies_hz || coeff[0].map((_, i) => i);
  return { values: coeff, times: blockStarts(times, lct), freqs, blockFrames: lct.block_length, ...clipExtent(lct, coeff.length) };
}

// Where the clip ends inside the image. The last block is filled past the
// clip's last frame by mirror padding (motioncore.lct: n_blocks = ceil(n_frames / N));
// the page draws time up to the clip's end only, so it needs n_frames, N and
// fps, which every /v1/lct answer carries. Without them: null fields, and the
// image is drawn block by block as before.
export function clipExtent(lct, nBlocks) {
  const n = Number(lct.n_frames);
  const N = Number(lct.block_length);
  const fps = Number(lct.fps);
  if (!(n >= 1 && N >= 1 && fps > 0) || nBlocks * N < n) return { nFrames: null, fps: null, padFrames: null };
  return { nFrames: n, fps, padFrames: nBlocks * N - n };
}

// The heat map's time axis starts at the first block's left edge: block_times_s are centres.
function blockStarts(centres, lct) {
  if (lct.block_length && lct.fps) {
    const half = lct.block_length / lct.fps / 2;
    return centres.map((t) => t - half);
  }
  return centres;
}

// --- harmonics -------------------------------------------------------------

export function harmonicsRequest(motionId, channel) {
  return { motion_id: motionId, channels: [channel] };
}


function meanOf(a) {
  let s = 0;
  for (const v of a) s += v;
  return a.length ? s / a.length : 0;
}

// The partials of one channel (motioncore.harmonics HarmonicDecomposition.to_dict):
// amplitudes and frequencies_hz are (C, K, N') over times_s; residual (C, N').
// Returns {times, partials: [{k, amplitude: a_k(t)[], frequency: mean Hz}], explainedVariance, noiseRms, unit,
// name}: name is the answer's own name for the row (the pose signal it holds, e.g. "RightLeg.logmap_x"
// for the channel RightLeg.Xrotation, "Hips.forward_velocity" for Hips.Zposition).
export function partialsFor(h, channel) {
  const names = h.channels || [];
  let row = names.indexOf(channel);
  if (row < 0 && names.length === 1) row = 0;
  if (row < 0 || !Array.isArray(h.amplitudes) || !h.amplitudes[row]) return null;
  const amps = h.amplitudes[row];
  const freqs = (h.frequencies_hz || [])[row] || [];
  const stride = h.frame_stride || 1;
  const times = h.times_s || amps[0].map((_, i) => (i * stride) / h.fps);
  const partials = amps.map((a, k) => ({ k: k + 1, amplitude: a, frequency: freqs[k] ? meanOf(freqs[k]) : null }));
  const ev = Array.isArray(h.explained_variance) ? h.explained_variance[row] : h.explained_variance;
  let noiseRms = null;
  if (Array.isArray(h.residual) && h.residual[row]) {
    const r = h.residual[row];
    noiseRms = Math.sqrt(meanOf(r.map((v) => v * v)));
  }
  // What the decomposed row holds (the pose signals: a log map, a velocity, a turning rate).
  const unit = Array.isArray(h.signal_units) && h.signal_units[row] ? h.signal_units[row] : unitOf(channel);
  return { times, partials, explainedVariance: typeof ev === "number" ? ev : null, noiseRms, unit, name: names[row] ?? channel };
}

// --- retime ----------------------------------------------------------------

function fmtValue(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Number.isInteger(v) ? String(v) : Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(3) : v.toPrecision(4);
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (Array.isArray(v)) {
    if (v.every((x) => typeof x === "number")) {
      if (v.length <= 4) return v.map(fmtValue).join(", ");
      return `${v.length} values, max ${fmtValue(Math.max(...v))}`;
    }
    return `${v.length} items`;
  }
  return String(v);
}

// What ran, first: the path (report.path: "tile", "overlap-add", ...), then the
// method it is part of and the method asked, each only when it says more
// ("overlap-add (method lct, asked: auto)"; "reparam"; a report without a path: its method).
export function ranText(r) {
  const ran = r.path || r.method;
  if (!ran) return "—";
  const more = [];
  if (r.method && r.method !== ran) more.push(`method ${r.method}`);
  if (r.method_requested && r.method_requested !== r.method) more.push(`asked: ${r.method_requested}`);
  return more.length ? `${ran} (${more.join(", ")})` : ran;
}

// The summary rows of a retime report (motioncore.retime RetimeReport.to_dict).
// The fields read by name are the ones the report has today; every other
// string the service adds (a method_path, a list of warnings, a string inside
// cycle or lct...) gets a row of its own under its own name, so a report that
// grows new fields is shown whole without a page change. Warnings (any field
// whose name says warning) come first and are flagged.
export function reportSummary(r, nOut, dtOut) {
  const rows = [];
  rows.push(["ran", ranText(r)]);
  const changed = cadenceWarning(r);
  if (r.cadence) rows.push(["cadence", { text: r.cadence, warn: changed != null }]);
  for (const text of keyWarnings(r)) rows.push(["warning", { text, warn: true }]);
  if (r.reason) rows.push(["why", r.reason]);
  rows.push(["frames", `${r.n_frames_in ?? "?"} → ${nOut}`]);
  const dIn = r.duration_in_s != null ? `${fmtValue(r.duration_in_s)} s → ` : "";
  rows.push(["duration", `${dIn}${fmtValue(nOut * dtOut)} s`]);
  if (r.factor != null) rows.push(["factor", fmtValue(r.factor)]);
  const c = r.cycle || {};
  if (c.period_frames != null) {
    rows.push(["cycle", `${fmtValue(c.period_frames)} frames (${fmtValue(c.period_s)} s), confidence ${fmtValue(c.confidence)}` +
      (c.cycles_in != null ? `, ${fmtValue(c.cycles_in)} cycles in the input` : "")]);
  } else if (r.cycle) {
    rows.push(["cycle", "none found"]);
  }
  rows.push(...stringRows("cycle", c));
  const l = r.lct || {};
  if (l.block_length != null) rows.push(["LCT", `block ${l.block_length}, blocks ${l.n_blocks_in} → ${l.n_blocks_out}`]);
  rows.push(...stringRows("LCT", l));
  rows.push(["loop", r.loop ? `yes${r.loop_cycles != null ? `, ${r.loop_cycles} cycles of ${fmtValue(r.loop_period_frames)} frames` : ""}` : "no"]);
  rows.push(...rootRows(r));
  for (const note of r.notes || []) rows.push(["note", note]);
  // Anything else the service adds, so nothing it reports is hidden.
  const known = new Set(["method", "method_requested", "path", "cadence", "reason", "fps", "n_frames_in", "n_frames_out", "factor",
    "duration_in_s", "duration_out_s", "cycle", "lct", "loop", "loop_cycles", "loop_period_frames",
    "root_velocity_per_s", "root_motion", "quality", "notes", "group_cycles"]);
  for (const [k, v] of Object.entries(r)) {
    if (known.has(k) || isWarningKey(k)) continue;
    const name = k.replace(/_/g, " ");
    if (v === null || typeof v !== "object") rows.push([name, fmtValue(v)]);
    else if (Array.isArray(v) && v.length && v.every((x) => typeof x === "string")) for (const x of v) rows.push([name, x]);
    else if (Array.isArray(v)) rows.push([name, fmtValue(v)]);
    else rows.push(...stringRows(name, v));
  }
  return rows;
}

// A figure rounded for reading: 3 significant digits, whole numbers from 100 up.
export function roundFigure(v) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "—";
  const r = Math.abs(v) >= 100 ? Math.round(v) : Number(v.toPrecision(3));
  return String(r === 0 ? 0 : r);
}

// The root's motion as a game applies it (motioncore.retime RetimeReport.root_motion:
// mean forward / sideways speed in the heading frame, turning rate, and the travel
// over one cycle; root_velocity_per_s: the world velocity of each root position
// channel, start to end), in numbers with their units. BVH positions are in the
// file's own units.
function rootRows(r) {
  const rows = [];
  const m = r.root_motion;
  if (m && typeof m === "object") {
    const parts = [];
    if (m.forward_speed_per_s != null) parts.push(`forward ${roundFigure(m.forward_speed_per_s)} units/s`);
    if (m.sideways_speed_per_s != null) parts.push(`sideways ${roundFigure(m.sideways_speed_per_s)} units/s`);
    if (m.turn_rate_deg_per_s != null) parts.push(`turning ${roundFigure(m.turn_rate_deg_per_s)}°/s`);
    rows.push(["root motion", `${m.joint ? `${m.joint}: ` : ""}${parts.join(", ") || "no speed reported"}`]);
    const c = m.per_cycle;
    if (c && typeof c === "object") {
      const travel = [];
      if (c.forward != null) travel.push(`forward ${roundFigure(c.forward)} units`);
      if (c.sideways != null) travel.push(`sideways ${roundFigure(c.sideways)} units`);
      if (c.turn_deg != null) travel.push(`turn ${roundFigure(c.turn_deg)}°`);
      if (travel.length) rows.push(["root per cycle", travel.join(", ")]);
    }
    const known = new Set(["joint", "forward_speed_per_s", "sideways_speed_per_s", "turn_rate_deg_per_s", "per_cycle"]);
    rows.push(...stringRows("root motion", Object.fromEntries(Object.entries(m).filter(([k]) => !known.has(k)))));
  }
  const v = r.root_velocity_per_s;
  if (v && typeof v === "object" && Object.keys(v).length) {
    rows.push(["root velocity (world)", Object.entries(v).map(([k, x]) => `${k} ${roundFigure(x)} units/s`).join(", ")]);
  }
  return rows;
}

const isWarningKey = (k) => /warning/i.test(k);

// The report's cadence sentence when it says the steps change (motioncore's
// report.cadence: "changed: steps slow down ...; feet will slide ..." for
// reparam/resample, "fitted to the loop: ... steps are 7% quicker ..."), else
// null: "kept: each step takes as long as in the input ..." is no warning.
export function cadenceWarning(r) {
  const c = r && r.cadence;
  return typeof c === "string" && c && !/^kept\b/i.test(c) ? c : null;
}

// Every warning in a report, as plain strings: a changed cadence first, then
// the top-level fields whose name says warning, in the order the service sent them.
export function reportWarnings(r) {
  const changed = cadenceWarning(r);
  return [...(changed ? [changed] : []), ...keyWarnings(r)];
}

// The top-level fields whose name says warning (a string or a list of strings;
// a list of objects gives each one's message/detail/text).
function keyWarnings(r) {
  const out = [];
  for (const [k, v] of Object.entries(r || {})) {
    if (!isWarningKey(k) || v == null) continue;
    for (const w of Array.isArray(v) ? v : [v]) {
      if (typeof w === "string") out.push(w);
      else if (w && typeof w === "object") out.push(String(w.message || w.detail || w.text || JSON.stringify(w)));
    }
  }
  return out;
}

// The string fields of a nested report object (and lists of strings) that
// the summary does not already read, one row each: "LCT method path | tile".
const READ_BY_NAME = new Set(["period_frames", "period_s", "confidence", "is_cyclic", "cycles_in",
  "block_length", "warp_ratio", "n_blocks_in", "n_blocks_out", "interior_blocks"]);
function stringRows(prefix, obj) {
  const rows = [];
  for (const [k, v] of Object.entries(obj || {})) {
    if (READ_BY_NAME.has(k)) continue;
    const name = `${prefix} ${k.replace(/_/g, " ")}`;
    if (typeof v === "string") rows.push([name, { text: v, warn: isWarningKey(k) }]);
    else if (Array.isArray(v) && v.length && v.every((x) => typeof x === "string")) {
      for (const x of v) rows.push([name, { text: x, warn: isWarningKey(k) }]);
    }
  }
  return rows;
}

// What each quality figure means and when it is bad (GUIDE.md, "Measuring retiming quality").
// A ratio the guide reads against 1 is flagged past 1.05; the other figures have
// no agreed threshold, so they are shown plainly.
const RATIO_FLAG = (v) => v > 1.05;
const NO_FLAG = () => false;
const QUALITY = {
  period_change: ["YIN period of the output over the input's, minus 1: 0 keeps the cycle", NO_FLAG],
  jump_ratio: ["max |Δy| / max |Δx|: above 1 means a discontinuity (flagged above 1.05)", RATIO_FLAG],
  acceleration_ratio: ["max |Δ²y| / max |Δ²x|: above 1 means a kink (flagged above 1.05)", RATIO_FLAG],
  jump_ratio_at_borders: ["the jump ratio within 2 frames of an LCT block border", RATIO_FLAG],
  acceleration_ratio_at_borders: ["the acceleration ratio within 2 frames of an LCT block border", RATIO_FLAG],
  seam_step_ratio: ["loop seam: the last→first step over the largest ordinary step (flagged above 1.05)", RATIO_FLAG],
  seam_velocity_change_ratio: ["loop seam: the velocity change there over the largest ordinary one", RATIO_FLAG],
  overshoot: ["how far the output leaves the input's value range, over that range", NO_FLAG],
  spectral_distance: ["1 − cosine similarity of the Welch amplitude spectra: 0 is the same spectrum", NO_FLAG],
  npss: ["normalized power spectrum similarity (LAFAN1): 0 is identical", NO_FLAG],
};

// One row per quality figure: [name, median, p90, max]; a scalar spans the three columns.
export function qualityRows(q) {
  return Object.entries(q).map(([k, v]) => {
    const [title, bad] = QUALITY[k] || ["", NO_FLAG];
    const name = { text: k.replace(/_/g, " "), title };
    if (v === null || v === undefined) return [name, { text: "— (not measured for this method)", span: 3 }];
    if (typeof v !== "object") return [name, { text: fmtValue(v), span: 3, warn: typeof v === "number" && bad(v) }];
    return [
      name,
      { text: fmtValue(v.median), warn: v.median != null && bad(v.median) },
      { text: fmtValue(v.p90), warn: v.p90 != null && bad(v.p90) },
      { text: fmtValue(v.max), warn: v.max != null && bad(v.max) },
    ];
  });
}

// The retimed motion as BVH: the job's result in the BVH form when the
// service offers it, else the same retime asked synchronously as BVH.
export async function retimedBvh(api, retimed) {
  if (retimed.job && retimed.job.resultUrl) {
    try {
      const text = await api.getText(retimed.job.resultUrl, "application/x-bvh");
      if (/^\s*HIERARCHY/.test(text)) return text;
    } catch (err) {
      if (!(err instanceof api.ApiError) || ![406, 415, 400].includes(err.status)) throw err;
    }
  }
  const response = await fetch("/v1/retime", {
    method: "POST",
    headers: { "Content-Type": "application/json", Accept: "application/x-bvh" },
    body: JSON.stringify(retimed.params),
  });
  if (!response.ok) {
    const body = await response.json().catch(() => ({ title: response.statusText }));
    throw new api.ApiError({ status: response.status, ...body });
  }
  return response.text();
}
