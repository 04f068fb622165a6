// The viewer's plots: one canvas per quantity, one line per policy (its colour and dash),
// a legend, and axes with round-numbered ticks. Reads viewer.series and viewer.scene.
"use strict";

const PLOTS = [
  ["distance", "distance to goal [m]"],
  ["formation_error", "inter-robot error [m]"],
  ["peak_force", "peak joint force [N]"],
  ["solve_ms", "solve time per replan [ms]"],
];
const LANE_COLORS = ["#1f5fbf", "#c2410c"];
const LANE_DASHES = [[], [7, 4]];

// Round tick values covering [lo, hi]: about `count` of them, steps of 1, 2 or 5 x 10^k.
function niceTicks(lo, hi, count) {
  const span = Math.max(hi - lo, 1e-12);
  const raw = span / Math.max(1, count);
  const power = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw) || 10 * power;
  const ticks = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) {
    ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return { ticks, step };
}

// The top of an axis from 0: the first tick at or above `value`.
function niceTop(value) {
  if (!(value > 0)) return 1;
  const { ticks } = niceTicks(0, value, 4);
  const last = ticks[ticks.length - 1];
  return last >= value ? last : last + (ticks[1] - ticks[0]);
}

function tickLabel(value, step) {
  const digits = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  return value.toFixed(Math.min(digits, 6));
}

// The points of one series to draw on `pixels` columns: all, or per column its first,
// smallest and largest value (so a spike survives the thinning).
function thinned(rows, key, pixels) {
  const points = rows.filter((r) => r[key] !== null && Number.isFinite(r[key]));
  if (points.length <= 2 * pixels || key === "solve_ms") return points.map((r) => [r.t, r[key]]);
  const t0 = points[0].t, t1 = points[points.length - 1].t;
  const width = (t1 - t0) / pixels || 1;
  const out = [];
  let column = -1, low = null, high = null;
  const flush = () => {
    if (low) {
      out.push(low.t <= high.t ? [low.t, low[key]] : [high.t, high[key]]);
      out.push(low.t <= high.t ? [high.t, high[key]] : [low.t, low[key]]);
    }
  };
  for (const r of points) {
    const c = Math.floor((r.t - t0) / width);
    if (c !== column) { flush(); column = c; low = r; high = r; continue; }
    if (r[key] < low[key]) low = r;
    if (r[key] > high[key]) high = r;
  }
  flush();
  return out;
}

function drawPlot(canvas, key, title, cursor) {
  const ratio = sizeCanvas(canvas);
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  const left = 44 * ratio, right = 10 * ratio, top = 20 * ratio, bottom = 20 * ratio;
  const pw = w - left - right, ph = h - top - bottom;
  ctx.clearRect(0, 0, w, h);
  let tmax = 0, vmax = 0;
  viewer.series.forEach((rows) => rows.forEach((r) => {
    tmax = Math.max(tmax, r.t);
    if (r[key] !== null && Number.isFinite(r[key])) vmax = Math.max(vmax, r[key]);
  }));
  tmax = niceTop(tmax);
  vmax = niceTop(vmax);
  const X = (t) => left + (t / tmax) * pw;
  const Y = (v) => top + ph - (v / vmax) * ph;
  ctx.font = `${11 * ratio}px system-ui, sans-serif`;
  ctx.fillStyle = "#333";
  ctx.textAlign = "left";
  ctx.textBaseline = "alphabetic";
  ctx.fillText(title, left, 13 * ratio);
  // grid and ticks
  ctx.lineWidth = ratio;
  const yt = niceTicks(0, vmax, 4), xt = niceTicks(0, tmax, 6);
  ctx.fillStyle = "#666";
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  for (const v of yt.ticks) {
    ctx.strokeStyle = v === 0 ? "#bbb" : "#eee";
    ctx.beginPath(); ctx.moveTo(left, Y(v)); ctx.lineTo(left + pw, Y(v)); ctx.stroke();
    ctx.fillText(tickLabel(v, yt.step), left - 4 * ratio, Y(v));
  }
  ctx.textAlign = "center";
  ctx.textBaseline = "top";
  xt.ticks.forEach((t, k) => {
    const last = k === xt.ticks.length - 1;
    ctx.strokeStyle = t === 0 ? "#bbb" : "#eee";
    ctx.beginPath(); ctx.moveTo(X(t), top); ctx.lineTo(X(t), top + ph); ctx.stroke();
    ctx.textAlign = last ? "right" : "center";  // the unit after the last, inside the canvas
    ctx.fillText(`${tickLabel(t, xt.step)}${last ? " s" : ""}`,
      last ? Math.min(X(t) + 8 * ratio, w - 2 * ratio) : X(t), top + ph + 4 * ratio);
  });
  // one line (or one marker per replan) per policy
  viewer.series.forEach((rows, i) => {
    const points = thinned(rows, key, Math.max(50, Math.round(pw / ratio)));
    ctx.strokeStyle = LANE_COLORS[i];
    ctx.fillStyle = LANE_COLORS[i];
    ctx.lineWidth = (i ? 1.6 : 2) * ratio;
    ctx.setLineDash(LANE_DASHES[i].map((d) => d * ratio));
    if (key === "solve_ms") {
      for (const [t, v] of points) marker(ctx, i, X(t), Y(v), 2.2 * ratio);
    } else {
      ctx.beginPath();
      points.forEach(([t, v], k) => (k ? ctx.lineTo(X(t), Y(v)) : ctx.moveTo(X(t), Y(v))));
      ctx.stroke();
    }
    ctx.setLineDash([]);
  });
  legend(ctx, w - right, top, ratio, key === "solve_ms");
  if (cursor !== null) {
    ctx.strokeStyle = "#888";
    ctx.lineWidth = ratio;
    ctx.beginPath(); ctx.moveTo(X(cursor), top); ctx.lineTo(X(cursor), top + ph); ctx.stroke();
  }
}

function marker(ctx, lane, x, y, r) {
  if (lane) { ctx.fillRect(x - r, y - r, 2 * r, 2 * r); return; }
  ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
}

// Each policy's line sample (or marker) and name, in a white box at the top right.
function legend(ctx, x1, y0, ratio, markers) {
  const names = viewer.scene ? viewer.scene.policies : [];
  if (!names.length) return;
  ctx.font = `${11 * ratio}px system-ui, sans-serif`;
  const width = Math.max(...names.map((n) => ctx.measureText(n).width)) + 34 * ratio;
  const height = names.length * 14 * ratio + 6 * ratio;
  const x0 = x1 - width - 4 * ratio;
  ctx.fillStyle = "rgba(255, 255, 255, 0.85)";
  ctx.strokeStyle = "#ddd";
  ctx.lineWidth = ratio;
  ctx.fillRect(x0, y0 + 2 * ratio, width, height);
  ctx.strokeRect(x0, y0 + 2 * ratio, width, height);
  names.forEach((name, i) => {
    const y = y0 + (12 + 14 * i) * ratio;
    ctx.strokeStyle = LANE_COLORS[i];
    ctx.fillStyle = LANE_COLORS[i];
    if (markers) marker(ctx, i, x0 + 14 * ratio, y, 2.5 * ratio);
    else {
      ctx.lineWidth = 2 * ratio;
      ctx.setLineDash(LANE_DASHES[i].map((d) => d * ratio));
      ctx.beginPath(); ctx.moveTo(x0 + 5 * ratio, y); ctx.lineTo(x0 + 24 * ratio, y); ctx.stroke();
      ctx.setLineDash([]);
    }
    ctx.fillStyle = "#333";
    ctx.textAlign = "left";
    ctx.textBaseline = "middle";
    ctx.fillText(name, x0 + 29 * ratio, y);
  });
}

function drawPlots() {
  const shown = viewer.lanes[0] ? viewer.lanes[0].frame.t : null;
  for (const [key, title] of PLOTS) {
    const canvas = document.getElementById(`plot-${key}`);
    if (canvas) drawPlot(canvas, key, title, shown);
  }
}

function sizeCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * ratio), h = Math.round(canvas.clientHeight * ratio);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return ratio;
}
