// Canvas drawing: curves with a cycle band (paper Fig. 8–11), the
// autocorrelation (Fig. 7b), the LCT time × frequency heat map (Fig. 4–6),
// harmonic partials, and a stick figure. No libraries; every plot sizes its
// canvas to its CSS box at the device pixel ratio so it stays sharp.

export const COLORS = {
  input: "#1f5fa8",
  output: "#c2410c",
  band: "rgba(120, 120, 120, 0.28)",
  axis: "#555",
  grid: "#e3e3e3",
  text: "#222",
  marker: "#b91c1c",
  hatch: "#9a9a9a", // the LCT's end block (holds the clip's end and its mirror padding)
};

export function setupCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const rect = canvas.getBoundingClientRect();
  const width = Math.max(50, Math.round(rect.width));
  const height = Math.max(50, Math.round(rect.height));
  if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
    canvas.width = Math.round(width * dpr);
    canvas.height = Math.round(height * dpr);
  }
  const ctx = canvas.getContext("2d", { willReadFrequently: true });
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  // Opaque white, so what is drawn reads the same in a screenshot or getImageData.
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, width, height);
  ctx.font = "12px system-ui, sans-serif";
  return { ctx, width, height };
}

function niceTicks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / count;
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const steps = [0.5, 1, 2, 5, 10].map((m) => m * mag);
  let i = steps.findIndex((s) => s >= raw);
  if (i < 0) i = steps.length - 1;
  const at = (step) => {
    const ticks = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) ticks.push(Number(v.toPrecision(12)));
    return ticks;
  };
  // A narrow axis must still get two labels (0 and 2 s, not 0 alone).
  let ticks = at(steps[i]);
  while (ticks.length < 2 && i > 0) ticks = at(steps[--i]);
  return ticks;
}

function fmt(v) {
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e4 || a < 1e-2)) return v.toExponential(1);
  return String(Number(v.toPrecision(4)));
}

// Axes frame shared by the line plots. Returns the mapping functions.
function frame(ctx, width, height, xr, yr, { xLabel = "", yLabel = "", top = 10 } = {}) {
  const m = { l: 52, r: 12, t: top, b: 34 };
  const w = width - m.l - m.r;
  const h = height - m.t - m.b;
  const sx = (x) => m.l + ((x - xr[0]) / (xr[1] - xr[0] || 1)) * w;
  const sy = (y) => m.t + h - ((y - yr[0]) / (yr[1] - yr[0] || 1)) * h;
  ctx.strokeStyle = COLORS.grid;
  ctx.fillStyle = COLORS.text;
  ctx.lineWidth = 1;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (const t of niceTicks(xr[0], xr[1], Math.max(2, Math.floor(w / 80)))) {
    ctx.beginPath();
    ctx.moveTo(sx(t), m.t);
    ctx.lineTo(sx(t), m.t + h);
    ctx.stroke();
    ctx.fillText(fmt(t), sx(t), m.t + h + 4);
  }
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const t of niceTicks(yr[0], yr[1], Math.max(2, Math.floor(h / 40)))) {
    ctx.beginPath();
    ctx.moveTo(m.l, sy(t));
    ctx.lineTo(m.l + w, sy(t));
    ctx.stroke();
    ctx.fillText(fmt(t), m.l - 4, sy(t));
  }
  ctx.strokeStyle = COLORS.axis;
  ctx.strokeRect(m.l, m.t, w, h);
  ctx.textAlign = "center";
  ctx.textBaseline = "bottom";
  ctx.fillText(xLabel, m.l + w / 2, height - 2);
  yAxisLabel(ctx, yLabel, m, h);
  return { sx, sy, m, w, h };
}

// A y-axis label, written upwards at the left edge, centred on the plot's height
// and kept inside the canvas: a label longer than the canvas is tall ("a_k(t),
// mean, × component" on a short plot ran off both ends) is set smaller, then
// on two lines. What was drawn, and where, is left in the canvas's
// data-ylabel and data-ylabel-box (CSS px: left top width height).
function yAxisLabel(ctx, text, m, h) {
  const canvas = ctx.canvas;
  const height = canvas.height / (window.devicePixelRatio || 1);
  const room = height - 4;
  let size = 12;
  let lines = [text];
  const widest = () => Math.max(...lines.map((l) => ctx.measureText(l).width));
  ctx.save();
  ctx.font = `${size}px system-ui, sans-serif`;
  if (widest() > room) {
    size = Math.max(10, Math.floor(12 * room / widest()));
    ctx.font = `${size}px system-ui, sans-serif`;
  }
  if (widest() > room) lines = splitInTwo(text);
  while (widest() > room && size > 8) ctx.font = `${--size}px system-ui, sans-serif`;
  const long = widest();
  const centre = Math.min(Math.max(m.t + h / 2, 2 + long / 2), height - 2 - long / 2);
  const lineHeight = size + 2;
  const x0 = 12 - ((lines.length - 1) * lineHeight) / 2;
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  lines.forEach((line, i) => ctx.fillText(line, -centre, x0 + i * lineHeight));
  ctx.restore();
  canvas.dataset.ylabel = lines.join(" ");
  canvas.dataset.ylabelBox = [x0 - size / 2, centre - long / 2, (lines.length - 1) * lineHeight + size, long]
    .map((v) => v.toFixed(1)).join(" ");
}

// Two lines of about equal length, split at the space nearest the middle.
function splitInTwo(text) {
  let best = -1;
  for (let i = text.indexOf(" "); i !== -1; i = text.indexOf(" ", i + 1)) {
    if (best < 0 || Math.abs(i - text.length / 2) < Math.abs(best - text.length / 2)) best = i;
  }
  return best < 0 ? [text] : [text.slice(0, best), text.slice(best + 1)];
}

function range(arrays) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const a of arrays) for (const v of a) if (Number.isFinite(v)) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!Number.isFinite(lo)) return [0, 1];
  if (hi - lo < 1e-9) return [lo - 1, hi + 1];
  const pad = (hi - lo) * 0.06;
  return [lo - pad, hi + pad];
}

function polyline(ctx, xs, ys, sx, sy) {
  ctx.beginPath();
  for (let i = 0; i < ys.length; i++) {
    const X = sx(xs[i]);
    const Y = sy(ys[i]);
    if (i === 0) ctx.moveTo(X, Y);
    else ctx.lineTo(X, Y);
  }
  ctx.stroke();
}

// series: [{x, y, color, dash, label, width}]; bands: [{x0, x1, label}]; cursor: x
export function drawCurves(canvas, { series, bands = [], cursor = null, xLabel, yLabel }) {
  const { ctx, width, height } = setupCanvas(canvas);
  const xr = range(series.map((s) => [s.x[0], s.x[s.x.length - 1]]));
  const xs = [Math.min(...series.map((s) => s.x[0])), Math.max(...series.map((s) => s.x[s.x.length - 1]))];
  const yr = range(series.map((s) => s.y));
  // The legend gets its own strip above the plot, so it never covers a curve
  // (the harmonics' k = 1 and k = 2 run along the top of theirs).
  const key = layoutLegend(ctx, series.filter((s) => s.label), 52, width - 12, 6);
  const f = frame(ctx, width, height, xs[1] > xs[0] ? xs : xr, yr, { xLabel, yLabel, top: key.bottom + 4 });
  for (const b of bands) {
    ctx.fillStyle = COLORS.band;
    const x0 = f.sx(b.x0);
    const x1 = f.sx(b.x1);
    ctx.fillRect(x0, f.m.t, x1 - x0, f.h);
    if (b.label) {
      ctx.fillStyle = "#444";
      ctx.textAlign = "left";
      ctx.textBaseline = "top";
      ctx.fillText(b.label, x0 + 4, f.m.t + 4);
    }
  }
  ctx.save();
  ctx.beginPath();
  ctx.rect(f.m.l, f.m.t, f.w, f.h);
  ctx.clip();
  for (const s of series) {
    ctx.strokeStyle = s.color;
    ctx.lineWidth = s.width || 1.6;
    ctx.setLineDash(s.dash || []);
    polyline(ctx, s.x, s.y, f.sx, f.sy);
  }
  ctx.setLineDash([]);
  if (cursor !== null) {
    ctx.strokeStyle = COLORS.marker;
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(f.sx(cursor), f.m.t);
    ctx.lineTo(f.sx(cursor), f.m.t + f.h);
    ctx.stroke();
  }
  ctx.restore();
  drawLegend(ctx, key.placed);
  // Where things landed, in CSS pixels, for the page's data attributes.
  return {
    plot: { left: f.m.l, top: f.m.t, width: f.w, height: f.h },
    legend: key.box,
    bands: bands.map((b) => [f.sx(b.x0), f.sx(b.x1)]),
  };
}

// Legend entries (a line sample, then the label) left to right from `left`,
// wrapping before `right`, in rows of 16 px from `top`. Returns where each
// entry goes and the box they fill ({left, top, width, height}, CSS px).
function layoutLegend(ctx, items, left, right, top) {
  const ROW = 16;
  const placed = [];
  let x = left;
  let row = 0;
  for (const s of items) {
    const w = 24 + ctx.measureText(s.label).width;
    if (x > left && x + w > right) {
      x = left;
      row += 1;
    }
    placed.push({ s, x, y: top + row * ROW + ROW / 2 });
    x += w + 14;
  }
  const height = placed.length ? (row + 1) * ROW : 0;
  const width = placed.length ? Math.max(...placed.map((p) => p.x + 24 + ctx.measureText(p.s.label).width)) - left : 0;
  return { placed, bottom: top + height, box: { left, top, width, height } };
}

function drawLegend(ctx, placed) {
  ctx.textAlign = "left";
  ctx.textBaseline = "middle";
  for (const { s, x, y } of placed) {
    ctx.strokeStyle = s.color;
    ctx.lineWidth = 2;
    ctx.setLineDash(s.dash || []);
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(x + 20, y);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = COLORS.text;
    ctx.fillText(s.label, x + 24, y);
  }
}

// Autocorrelation against lag, with the detected period marked.
export function drawAutocorrelation(canvas, { lags, values, period, xLabel }) {
  const { ctx, width, height } = setupCanvas(canvas);
  const xr = [lags[0], lags[lags.length - 1]];
  const yr = range([values, [0]]);
  const f = frame(ctx, width, height, xr, yr, { xLabel, yLabel: "autocorrelation" });
  ctx.strokeStyle = COLORS.axis;
  ctx.beginPath();
  ctx.moveTo(f.m.l, f.sy(0));
  ctx.lineTo(f.m.l + f.w, f.sy(0));
  ctx.stroke();
  ctx.strokeStyle = COLORS.input;
  ctx.lineWidth = 1.6;
  polyline(ctx, lags, values, f.sx, f.sy);
  if (period != null && Number.isFinite(period)) {
    ctx.strokeStyle = COLORS.marker;
    ctx.setLineDash([4, 3]);
    ctx.beginPath();
    ctx.moveTo(f.sx(period), f.m.t);
    ctx.lineTo(f.sx(period), f.m.t + f.h);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = COLORS.marker;
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.fillText(`period ${fmt(period)}`, f.sx(period) + 4, f.m.t + 4);
  }
}

// A perceptually ordered map (viridis-like), from a few control points.
const VIRIDIS = [
  [68, 1, 84], [72, 40, 120], [62, 73, 137], [49, 104, 142], [38, 130, 142],
  [31, 158, 137], [53, 183, 121], [109, 205, 89], [180, 222, 44], [253, 231, 37],
];

export function colormap(v) {
  const x = Math.min(1, Math.max(0, v)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const t = x - i;
  return VIRIDIS[i].map((c, k) => Math.round(c + (VIRIDIS[i + 1][k] - c) * t));
}

// values[b][k]: block b (time), bin k (frequency). Log magnitude, so the
// weak high harmonics stay visible beside the fundamental.
//
// With nFrames, blockFrames and fps (the clip's length and the block's), the
// time axis runs from the first frame to the clip's end: block b covers
// frames b·N … min((b+1)·N, nFrames), so the last block is drawn only over
// the frames it holds of the clip, never over its mirror padding. When it
// holds padding, its coefficients describe the padded frames and the clip's
// unfolded right border too (often a broadband, bright column): it is hatched,
// and left out of the colour scale and of the frequency crop.
export function drawHeatmap(canvas, { values, times, freqs, nFrames = null, blockFrames = null, fps = null, padFrames = null,
  timeLabel = "time (s)", freqLabel = "frequency (Hz)" }) {
  const { ctx, width, height } = setupCanvas(canvas);
  const nT = values.length;
  const nAll = nT ? values[0].length : 0;
  const clipped = nFrames != null && blockFrames != null && fps != null;
  // The block holding the clip's end and its padding, when there is one to set apart.
  const endBlock = clipped && padFrames > 0 && nT > 1 ? nT - 1 : -1;
  const scored = values.filter((_, b) => b !== endBlock);
  // Motion lives at low frequencies: show the bins that hold 99.9% of the
  // energy (at least 8), not a tall image that is dark above a few hertz.
  const energy = new Array(nAll).fill(0);
  let total = 0;
  for (const row of scored) row.forEach((v, k) => { energy[k] += v * v; total += v * v; });
  let nF = nAll;
  if (total > 0) {
    let acc = 0;
    for (let k = 0; k < nAll; k++) {
      acc += energy[k];
      if (acc >= 0.999 * total) { nF = k + 1; break; }
    }
    nF = Math.min(nAll, Math.max(8, Math.ceil(nF * 1.25)));
  }
  freqs = freqs.slice(0, nF);
  const m = { l: 52, r: 74, t: 10, b: 34 };
  const w = width - m.l - m.r;
  const h = height - m.t - m.b;
  let hi = 0;
  for (const row of scored) for (let k = 0; k < nF; k++) hi = Math.max(hi, Math.abs(row[k]));
  const floor = hi * 1e-3;
  const scale = (v) => (hi > 0 ? Math.log10(Math.max(Math.abs(v), floor) / floor) / Math.log10(hi / floor || 10) : 0);
  const img = document.createElement("canvas");
  img.width = Math.max(1, nT);
  img.height = Math.max(1, nF);
  const ictx = img.getContext("2d");
  const pixels = ictx.createImageData(img.width, img.height);
  for (let b = 0; b < nT; b++) {
    for (let k = 0; k < nF; k++) {
      const [r, g, bl] = colormap(scale(values[b][k]));
      const p = ((nF - 1 - k) * img.width + b) * 4; // low frequencies at the bottom
      pixels.data[p] = r;
      pixels.data[p + 1] = g;
      pixels.data[p + 2] = bl;
      pixels.data[p + 3] = 255;
    }
  }
  ictx.putImageData(pixels, 0, 0);
  ctx.imageSmoothingEnabled = false;
  // Time axis: [t0, tMax) in seconds; block b spans [blockStart(b), blockEnd(b)).
  const t0 = clipped ? 0 : times[0] || 0;
  const tMax = clipped ? nFrames / fps
    : times.length > 1 ? times[times.length - 1] + (times[1] - times[0]) : (times[0] || 0) + 1;
  const tx = (t) => m.l + ((t - t0) / (tMax - t0 || 1)) * w;
  const blockPx = [];
  for (let b = 0; b < nT; b++) {
    const [s0, s1] = clipped
      ? [(b * blockFrames) / fps, (Math.min((b + 1) * blockFrames, nFrames)) / fps]
      : [t0 + ((tMax - t0) * b) / nT, t0 + ((tMax - t0) * (b + 1)) / nT];
    const x0 = tx(s0);
    const x1 = tx(s1);
    blockPx.push([x0, x1]);
    ctx.drawImage(img, b, 0, 1, nF, x0, m.t, x1 - x0, h);
  }
  if (endBlock >= 0) {
    const [x0, x1] = blockPx[endBlock];
    ctx.save();
    ctx.beginPath();
    ctx.rect(x0, m.t, x1 - x0, h);
    ctx.clip();
    ctx.strokeStyle = COLORS.hatch;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    for (let x = x0 - h; x < x1; x += 7) {
      ctx.moveTo(x, m.t + h);
      ctx.lineTo(x + h, m.t);
    }
    ctx.stroke();
    ctx.restore();
  }
  ctx.strokeStyle = COLORS.axis;
  ctx.strokeRect(m.l, m.t, w, h);
  // Axes: time from the clip's first frame; bins are labelled at their centres.
  ctx.fillStyle = COLORS.text;
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  for (const t of niceTicks(t0, tMax, Math.max(2, Math.floor(w / 80)))) {
    ctx.fillText(fmt(t), tx(t), m.t + h + 4);
  }
  ctx.textBaseline = "bottom";
  ctx.fillText(timeLabel, m.l + w / 2, height - 2);
  const fMax = freqs.length ? freqs[freqs.length - 1] + (freqs.length > 1 ? (freqs[1] - freqs[0]) / 2 : 0) : 1;
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const fr of niceTicks(0, fMax, Math.max(2, Math.floor(h / 40)))) {
    ctx.fillText(fmt(fr), m.l - 4, m.t + h - (fr / (fMax || 1)) * h);
  }
  yAxisLabel(ctx, freqLabel, m, h);
  // Colour bar.
  for (let i = 0; i < h; i++) {
    const [r, g, b] = colormap(1 - i / h);
    ctx.fillStyle = `rgb(${r},${g},${b})`;
    ctx.fillRect(width - m.r + 10, m.t + i, 12, 1.5);
  }
  ctx.fillStyle = COLORS.text;
  ctx.textAlign = "left";
  ctx.textBaseline = "top";
  ctx.fillText("max", width - m.r + 25, m.t);
  ctx.textBaseline = "bottom";
  ctx.fillText("−60 dB", width - m.r + 25, m.t + h);
  return {
    max: hi, nT, nF: nAll, nShown: nF, fShown: freqs[nF - 1],
    plot: { left: m.l, top: m.t, width: w, height: h },
    tEnd: tMax, blockPx, endBlock,
  };
}

// --- stick figure -----------------------------------------------------------

// The view: the up axis to screen-up, then a yaw about it. makeView returns
// p -> [screen x, screen y, depth] (depth > 0 is nearer the viewer).
export function makeView(up = "Y", yawDeg = 35, pitchDeg = 10) {
  const yaw = (yawDeg * Math.PI) / 180;
  const pitch = (pitchDeg * Math.PI) / 180;
  return (p) => {
    const [x, y, z] = up === "Z" ? [p[0], p[2], -p[1]] : [p[0], p[1], p[2]];
    const x1 = Math.cos(yaw) * x + Math.sin(yaw) * z;
    const z1 = -Math.sin(yaw) * x + Math.cos(yaw) * z;
    const y2 = Math.cos(pitch) * y - Math.sin(pitch) * z1;
    const z2 = Math.sin(pitch) * y + Math.cos(pitch) * z1;
    return [x1, y2, z2];
  };
}

// The yaw (degrees) that turns the root's overall travel to screen-right, then
// 30° toward the viewer: a three-quarter view of a walk, whichever way it goes.
export function travelYaw(poses, up = "Y") {
  if (!poses || poses.length < 2) return 35;
  const a = poses[0];
  const b = poses[poses.length - 1];
  const dx = b[0] - a[0];
  const dz = up === "Z" ? -(b[1] - a[1]) : b[2] - a[2];
  if (Math.hypot(dx, dz) < 1e-6) return 35;
  return (Math.atan2(dz, dx) * 180) / Math.PI - 30;
}

// Project every frame once. The camera follows the root across the screen
// (its screen x is subtracted), so the figure stays large; the ground marks
// scroll by the same amount, so the travel is still visible.
export function projectPoses(poses, project) {
  const frames = [];
  let lo = [Infinity, Infinity];
  let hi = [-Infinity, -Infinity];
  for (const pose of poses) {
    const n = pose.length / 3;
    const pts = new Float64Array(n * 3);
    const root = project([pose[0], pose[1], pose[2]]);
    for (let i = 0; i < n; i++) {
      const q = project([pose[3 * i], pose[3 * i + 1], pose[3 * i + 2]]);
      pts[3 * i] = q[0] - root[0];
      pts[3 * i + 1] = q[1];
      pts[3 * i + 2] = q[2];
      lo = [Math.min(lo[0], pts[3 * i]), Math.min(lo[1], q[1])];
      hi = [Math.max(hi[0], pts[3 * i]), Math.max(hi[1], q[1])];
    }
    frames.push({ pts, rootX: root[0] });
  }
  return { frames, box: { lo, hi } };
}

export function drawSkeleton(canvas, { rig, frame, box, color = COLORS.input, label = "" }) {
  const { ctx, width, height } = setupCanvas(canvas);
  ctx.fillStyle = "#fbfbf8";
  ctx.fillRect(0, 0, width, height);
  const pad = 18;
  const spanX = box.hi[0] - box.lo[0] || 1;
  const spanY = box.hi[1] - box.lo[1] || 1;
  const s = Math.min((width - 2 * pad) / spanX, (height - 2 * pad - 14) / spanY);
  const ox = (width - s * spanX) / 2;
  const oy = (height - 14 - s * spanY) / 2 + 14;
  const src = frame.pts;
  const pts = [];
  for (let i = 0; i < src.length; i += 3) pts.push([ox + (src[i] - box.lo[0]) * s, oy + (box.hi[1] - src[i + 1]) * s, src[i + 2]]);
  // Ground at the lowest point of the whole clip, with marks that scroll as the root travels.
  const ground = oy + spanY * s;
  ctx.strokeStyle = "#c9c9c0";
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(pad / 2, ground);
  ctx.lineTo(width - pad / 2, ground);
  const spacing = spanY / 4;
  const shift = ((frame.rootX % spacing) + spacing) % spacing;
  for (let gx = box.lo[0] - spacing * 4 - shift; gx < box.hi[0] + spacing * 4; gx += spacing) {
    const X = ox + (gx - box.lo[0]) * s;
    if (X < pad / 2 || X > width - pad / 2) continue;
    ctx.moveTo(X, ground);
    ctx.lineTo(X - 8, ground + 8);
  }
  ctx.stroke();
  // Far bones first, so near ones draw over them.
  const bones = rig.bones.slice().sort((a, b) => (pts[a[0]][2] + pts[a[1]][2]) - (pts[b[0]][2] + pts[b[1]][2]));
  const zs = pts.map((p) => p[2]);
  const zlo = Math.min(...zs);
  const zspan = Math.max(...zs) - zlo || 1;
  ctx.lineCap = "round";
  for (const [a, b] of bones) {
    const near = ((pts[a][2] + pts[b][2]) / 2 - zlo) / zspan;
    ctx.strokeStyle = color;
    ctx.globalAlpha = 0.45 + 0.55 * near;
    ctx.lineWidth = 2 + 2 * near;
    ctx.beginPath();
    ctx.moveTo(pts[a][0], pts[a][1]);
    ctx.lineTo(pts[b][0], pts[b][1]);
    ctx.stroke();
  }
  ctx.globalAlpha = 1;
  ctx.fillStyle = "#222";
  for (let j = 0; j < rig.joints.length; j++) {
    ctx.beginPath();
    ctx.arc(pts[j][0], pts[j][1], 2.2, 0, Math.PI * 2);
    ctx.fill();
  }
  if (label) {
    ctx.fillStyle = COLORS.text;
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.fillText(label, 8, 6);
  }
}

// One message in an empty plot, so a blank panel is never a mystery.
export function drawMessage(canvas, text) {
  const { ctx, width, height } = setupCanvas(canvas);
  ctx.fillStyle = "#777";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillText(text, width / 2, height / 2);
}

// Whether a canvas has anything drawn on it (used by the page's own data attributes).
export function inkFraction(canvas) {
  const ctx = canvas.getContext("2d");
  const { width, height } = canvas;
  if (!width || !height) return 0;
  const data = ctx.getImageData(0, 0, width, height).data;
  let ink = 0;
  // Every 4th pixel that is not the white background.
  for (let i = 0; i < data.length; i += 16) if (data[i] < 250 || data[i + 1] < 250 || data[i + 2] < 250) ink++;
  return ink / (data.length / 16);
}
