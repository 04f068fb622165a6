// The mrcap viewer page: keeps what the server's session sends, draws it once per animation
// frame (acknowledging each update drawn, which paces the server), and sends back what the
// user does. Every message is plain JSON over one WebSocket (training/viewer/session.py lists
// them). plots.js, world.js and gif.js hold the drawing and the recorder.
"use strict";

const ROW_KEYS = ["t", "distance", "formation_error", "peak_force", "solve_ms", "x", "y",
  "iterations", "cost", "solver_status"];
const LOG_ROWS = 300;
const $ = (id) => document.getElementById(id);

const viewer = {
  ws: null, scene: null, lanes: [], series: [], log: [], updates: 0, frames: 0, drawn: 0,
  errors: [], playing: false, episode: -1, drag: null, view: null, zoomed: false,
  replayed: null, seq: 0, acked: 0, dirty: false, fresh: false, pushMode: false,
  overlays: { forces: false, wheels: false }, rtf: null, clock: [], recorder: null, gif: null,
  pendingParam: null,
};
window.viewer = viewer;

// ------------------------------------------------------------------------------ connection

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws`);
  viewer.ws = ws;
  ws.onopen = () => {
    $("connection").textContent = "connected";
    send({ type: "ack", seq: 0 });  // this page acknowledges what it draws: pace it
    send({ type: "hello" });
    send({ type: "files" });
  };
  ws.onmessage = (event) => receive(JSON.parse(event.data));
  ws.onclose = (event) => {
    $("connection").textContent = `disconnected (${event.code}; reload the page)`;
  };
}

function send(message) {
  if (viewer.ws && viewer.ws.readyState === WebSocket.OPEN) viewer.ws.send(JSON.stringify(message));
}

function receive(m) {
  if (m.type === "scene") setScene(m);
  else if (m.type === "frames") setFrames(m);
  else if (m.type === "error") showError(m);
  else if (m.type === "saved") { notice(`saved ${m.path}`); send({ type: "files" }); }
  else if (m.type === "files") setFiles(m.names);
  else if (m.type === "replayed") setReplayed(m);
  else if (m.type === "event") notice(m.message);
  else if (m.type === "speed") $("speed").value = String(m.value);
}

function showError(m) {
  viewer.errors.push(m.message);
  $("error").textContent = m.message;
  $("notice").textContent = "";
  if (m.request === "edit") send({ type: "hello" });  // undo the refused edit on the page
  if (m.request === "param" && viewer.pendingParam) {
    const key = viewer.pendingParam;
    const row = $(`row-${key}`);
    if (row) {
      row.classList.add("bad");
      row.title = `refused: ${m.message}`;
    }
    const current = viewer.scene.params.find((r) => r.key === key);
    const input = $(`param-${key}`);
    if (current && input) input.value = showValue(current.value);  // the value in use
    const slider = $(`slider-${key}`);
    if (current && slider && typeof current.value === "number") {
      slider.value = String(sliderPosition(current, current.value));
    }
    viewer.pendingParam = null;
  }
}

function notice(text) { $("notice").textContent = text; }

// ------------------------------------------------------------------------------ scene

function setScene(s) {
  const fresh = s.episode !== viewer.episode;
  const first = viewer.scene === null;
  const policiesChanged = !viewer.scene || viewer.scene.policies.join() !== s.policies.join();
  viewer.scene = s;
  if (fresh) {
    viewer.episode = s.episode;
    viewer.series = s.policies.map(() => []);
    viewer.log = [];
    viewer.lanes = [];
    viewer.clock = [];
    if (!viewer.pendingParam) $("error").textContent = "";
  }
  $("scene-name").textContent = `${s.name}: ${s.n_robots} robots, ${s.world} world, seed ${s.seed}`;
  $("seed").value = s.seed;
  $("robots").value = s.n_robots;
  $("world").value = s.world;
  $("mode").value = s.mode;
  if (s.references) fillSelect($("reference"), s.references, s.reference);
  else $("reference").value = s.reference;
  $("policy0").value = s.policies[0];
  $("policy1").value = s.policies[1] || "";
  $("speed").value = String(s.speed);
  $("undo").disabled = !s.undo;
  if (!$("push-gain").value) $("push-gain").value = String(Math.round(s.team_mass));
  fillSelect($("formation"), s.formations.concat(s.formation === "custom" ? ["custom"] : []),
    s.formation);
  $("policy-names").innerHTML = s.known_policies.map((n) => `<option value="${escapeHtml(n)}">`).join("");
  $("events").innerHTML = s.events.map((e) => `<li>${escapeHtml(e)}</li>`).join("");
  buildPanels(s.policies);
  if (first || policiesChanged || !viewer.zoomed) fitView();
  buildParams(s.params);
  buildPlaces(s);
  renderLog();
  requestDraw();
}

function fillSelect(select, names, value) {
  select.innerHTML = names.map((n) => `<option>${escapeHtml(n)}</option>`).join("");
  select.value = value;
}

function escapeHtml(text) {
  return String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

function buildPanels(policies) {
  const panels = $("panels");
  if (panels.children.length === policies.length) {
    policies.forEach((p, i) => { panels.children[i].querySelector(".name").textContent = p; });
  } else {
    panels.innerHTML = "";
    policies.forEach((p, i) => {
      const div = document.createElement("div");
      div.className = "panel";
      div.innerHTML = `<h3><span class="name" style="color:${LANE_COLORS[i]}">${escapeHtml(p)}</span>` +
        `<span id="status${i}" class="status">ready</span></h3><canvas id="world${i}"></canvas>`;
      panels.appendChild(div);
      attachMouse(div.querySelector("canvas"));
    });
  }
  const plots = $("plots");
  if (!plots.children.length) {
    PLOTS.forEach(([key]) => {
      const c = document.createElement("canvas");
      c.id = `plot-${key}`;
      plots.appendChild(c);
    });
  }
}

function showValue(v) {
  const one = (x) => (typeof x === "number" ? String(Number(x.toPrecision(6))) : String(x));
  return Array.isArray(v) ? v.map(one).join(", ") : one(v);
}

function buildParams(rows) {
  const body = $("params").querySelector("tbody");
  const shown = viewer.scene.policies.some((p) => p.startsWith("mpc"));
  const visible = rows.filter((r) => r.section !== "mpc" || shown);
  const keys = visible.map((r) => r.key).join();
  if (body.dataset.keys === keys) {  // same rows: update in place, a dragged slider keeps focus
    for (const r of visible) showParam(r);
    return;
  }
  body.dataset.keys = keys;
  body.innerHTML = "";
  for (const r of visible) {
    const tr = document.createElement("tr");
    tr.id = `row-${r.key}`;
    const name = document.createElement("td");
    name.textContent = r.key;
    name.title = r.doc;
    const cell = document.createElement("td");
    let input;
    if (r.kind === "choice" || r.kind === "bool") {
      input = document.createElement("select");
      const names = r.kind === "bool" ? ["true", "false"] : r.choices;
      fillSelect(input, names, String(r.value));
    } else {
      input = document.createElement("input");
      input.value = showValue(r.value);
    }
    input.id = `param-${r.key}`;
    input.title = r.doc;
    input.addEventListener("change", () => {
      sendParam(r, input.value);
      const slider = $(`slider-${r.key}`);
      const typed = Number(input.value);
      if (slider && input.value.trim() !== "" && Number.isFinite(typed)) {
        slider.value = String(sliderPosition(r, typed));
      }
    });
    cell.appendChild(input);
    if (r.min !== null && r.min !== undefined) cell.appendChild(makeSlider(r, input));
    const unit = document.createElement("td");
    unit.textContent = r.unit || (r.kind === "int" ? "count" : "—");
    unit.className = "muted";
    tr.append(name, cell, unit);
    body.appendChild(tr);
  }
}

// ---------------------------------------------------------------- parameter sliders

const SLIDER_STEPS = 1000;
const SLIDER_DELAY_MS = 250;

// A slider position (0..SLIDER_STEPS) to a value of row r: linear, or logarithmic.
function sliderValue(r, position) {
  const t = position / SLIDER_STEPS;
  const v = r.log ? r.min * Math.pow(r.max / r.min, t) : r.min + t * (r.max - r.min);
  return r.kind === "int" ? Math.round(v) : Number(v.toPrecision(3));
}

function sliderPosition(r, value) {
  const v = Math.min(Math.max(value, r.min), r.max);
  const t = r.log ? Math.log(v / r.min) / Math.log(r.max / r.min) : (v - r.min) / (r.max - r.min);
  return Math.round(t * SLIDER_STEPS);
}

function makeSlider(r, input) {
  const slider = document.createElement("input");
  slider.type = "range";
  slider.className = "param-slider";
  slider.id = `slider-${r.key}`;
  slider.min = "0";
  slider.max = String(SLIDER_STEPS);
  slider.step = "1";
  slider.value = String(sliderPosition(r, r.value));
  slider.title = `${r.key}: ${r.min} to ${r.max}${r.log ? " (log scale)" : ""}`;
  slider.setAttribute("aria-label", `${r.key} slider`);
  let timer = null;
  const commit = () => {
    clearTimeout(timer);
    timer = null;
    const value = sliderValue(r, Number(slider.value));
    if (value === viewer.scene.params.find((p) => p.key === r.key)?.value) return;
    sendParam(r, String(value));
  };
  slider.addEventListener("input", () => {
    input.value = showValue(sliderValue(r, Number(slider.value)));  // the typed field follows
    clearTimeout(timer);
    timer = setTimeout(commit, SLIDER_DELAY_MS);
  });
  slider.addEventListener("change", commit);
  return slider;
}

// The value in use of row r into its typed field and slider (not the one being edited).
function showParam(r) {
  const row = $(`row-${r.key}`);
  if (row && viewer.pendingParam !== r.key) {
    row.classList.remove("bad");
    row.title = "";
  }
  const input = $(`param-${r.key}`);
  const slider = $(`slider-${r.key}`);
  const editing = document.activeElement;
  if (input && input !== editing && slider !== editing) {
    input.value = r.kind === "bool" || r.kind === "choice" ? String(r.value) : showValue(r.value);
  }
  if (slider && slider !== editing && typeof r.value === "number") {
    slider.value = String(sliderPosition(r, r.value));
  }
}

function parseValue(kind, text) {
  const t = text.trim();
  if (t === "") return null;
  if (kind === "bool") return t === "true";
  if (kind === "choice" || kind === "text") return t;
  if (kind === "floats") {
    const parts = t.replace(/^\[|\]$/g, "").split(",").map((v) => v.trim());
    return parts.map((v) => (v !== "" && Number.isFinite(Number(v)) ? Number(v) : v));
  }
  return t !== "" && Number.isFinite(Number(t)) ? Number(t) : t;
}

function sendParam(row, text) {
  viewer.pendingParam = row.key;
  send({ type: "param", key: row.key, value: parseValue(row.kind, text) });
}

// The start, the goal and every pole as typed fields (x, y [m]; a pole's radius r [m]).
function buildPlaces(s) {
  const body = $("places").querySelector("tbody");
  body.innerHTML = "";
  const number = (value, id) => `<input id="${id}" type="number" step="0.1" value="${Number(value.toFixed(3))}">`;
  const rows = [["start", s.start, null], ["goal", s.goal, null]];
  s.obstacles.forEach((o, i) => rows.push([`pole ${i}`, o, i]));
  for (const [label, p, i] of rows) {
    const id = i === null ? label : `pole${i}`;
    const tr = document.createElement("tr");
    tr.innerHTML = `<td>${label}</td><td>${number(p[0], `${id}-x`)}</td><td>${number(p[1], `${id}-y`)}</td>` +
      `<td>${i === null ? "" : number(p[2], `${id}-r`)}</td>` +
      `<td>${i === null ? "" : `<button id="${id}-remove" title="remove pole ${i}">✕</button>`}</td>`;
    body.appendChild(tr);
    tr.querySelectorAll("input").forEach((input) => input.addEventListener("change", () => placeChanged(id, i)));
    if (i !== null) tr.querySelector("button").onclick = () =>
      sendEdit({ obstacles: viewer.scene.obstacles.filter((_, k) => k !== i) });
  }
}

function placeChanged(id, index) {
  const value = (axis) => Number($(`${id}-${axis}`).value);
  if (index === null) { sendEdit({ [id]: [value("x"), value("y")] }); return; }
  const obstacles = viewer.scene.obstacles.map((o) => o.slice());
  obstacles[index] = [value("x"), value("y"), value("r")];
  sendEdit({ obstacles });
}

function sendEdit(fields) { send({ type: "edit", ...fields }); }

// ------------------------------------------------------------------------------ frames

function toRow(values) {
  const row = {};
  ROW_KEYS.forEach((k, i) => { row[k] = values[i] === undefined ? null : values[i]; });
  return row;
}

// Keep an update's state; drawing waits for the next animation frame.
function setFrames(m) {
  viewer.playing = m.playing;
  if (m.seq) viewer.seq = Math.max(viewer.seq, m.seq);
  m.lanes.forEach((lane, i) => {
    const previous = viewer.lanes[i];
    viewer.lanes[i] = { frame: lane.frame, count: lane.count, policy: lane.policy,
      path: m.seek ? lane.path : null };
    if (m.seek) return;
    if (m.history || !viewer.series[i] || (previous && previous.count > lane.count)) {
      viewer.series[i] = [];
      viewer.log = viewer.log.filter((r) => r.lane !== i);
    }
    for (const values of lane.rows) {
      const row = toRow(values);
      viewer.series[i].push(row);
      if (row.solve_ms !== null) viewer.log.push({ lane: i, ...row });
    }
  });
  if (viewer.log.length > 4 * LOG_ROWS) viewer.log = viewer.log.slice(-LOG_ROWS);
  if (!m.seek) {
    viewer.fresh = true;
    const f = viewer.lanes[0] && viewer.lanes[0].frame;
    if (f) {
      viewer.clock.push([performance.now(), f.t, m.playing]);
      if (viewer.clock.length > 120) viewer.clock.shift();
    }
  }
  viewer.frames += 1;
  viewer.logDirty = true;
  requestDraw();
}

function requestDraw() {
  if (viewer.dirty) return;
  viewer.dirty = true;
  if (document.hidden) setTimeout(draw, 0);  // no animation frames in a hidden tab
  else requestAnimationFrame(draw);
}

// Draw the newest state, then acknowledge the newest update drawn.
function draw() {
  viewer.dirty = false;
  drawAll();
  if (viewer.fresh) { viewer.updates += 1; viewer.fresh = false; }
  viewer.drawn += 1;
  if (viewer.seq > viewer.acked) {
    viewer.acked = viewer.seq;
    send({ type: "ack", seq: viewer.seq });
  }
}

function drawAll() {
  if (!viewer.scene || !viewer.view) return;
  viewer.scene.policies.forEach((_, i) => {
    const canvas = $(`world${i}`);
    if (canvas) drawWorld(canvas, i);
  });
  drawPlots();
  showStatus();
  if (viewer.logDirty && $("solver-details").open) renderLog();
}

function showStatus() {
  $("play").textContent = viewer.playing ? "❚❚ pause" : "▶ play";
  let count = 0;
  viewer.lanes.forEach((lane, i) => {
    count = Math.max(count, lane.count);
    const f = lane.frame;
    const status = $(`status${i}`);
    if (!status) return;
    const word = f.status === "running" ? (viewer.playing ? "running" : "paused") : f.status;
    status.textContent = `${word} · t = ${f.t.toFixed(1)} s · ${f.distance.toFixed(3)} m to goal`;
    status.className = `status ${f.status}`;
  });
  const timeline = $("timeline");
  timeline.max = Math.max(0, count - 1);
  const first = viewer.lanes[0] && viewer.lanes[0].frame;
  if (first) {
    if (!viewer.lanes[0].path && document.activeElement !== timeline) timeline.value = first.i;
    $("clock").textContent = `t = ${first.t.toFixed(1)} s`;
  }
  showRealTime();
}

// Sim seconds per wall second over the last second of updates drawn while playing.
function showRealTime() {
  const now = performance.now();
  const recent = viewer.clock.filter(([wall, , playing]) => playing && now - wall < 1500);
  viewer.rtf = null;
  if (viewer.playing && recent.length >= 2) {
    const [w0, t0] = recent[0], [w1, t1] = recent[recent.length - 1];
    if (w1 > w0) viewer.rtf = (t1 - t0) / ((w1 - w0) / 1000);
  }
  $("rtf").textContent = viewer.rtf === null ? "—" : `×${viewer.rtf.toFixed(1)} real time`;
}

function renderLog() {
  viewer.logDirty = false;
  const body = $("solver-log").querySelector("tbody");
  const rows = viewer.log.slice(-LOG_ROWS).reverse();
  const names = viewer.scene ? viewer.scene.policies : [];
  const cell = (v, digits) => (v === null || v === undefined ? "—" :
    typeof v === "number" ? Number(v.toPrecision(digits)) : escapeHtml(v));
  body.innerHTML = rows.map((r) => `<tr><td>${r.t.toFixed(1)}</td>` +
    `<td style="color:${LANE_COLORS[r.lane]}">${escapeHtml(names[r.lane] || r.lane)}</td>` +
    `<td>${cell(r.iterations, 6)}</td><td>${cell(r.cost, 3)}</td><td>${cell(r.solve_ms, 3)}</td>` +
    `<td>${cell(r.solver_status)}</td></tr>`).join("");
}

// ------------------------------------------------------------------------------ files

function setFiles(names) {
  const results = names.filter((n) => n.toLowerCase().endsWith(".json"));
  fillSelect($("replay-name"), results, results[0] || "");
}

function setReplayed(m) {
  viewer.replayed = m;
  const rows = m.rows.map((r) => `${r.key}: recorded ${r.recorded}, replayed ${r.replayed}`);
  $("replay-result").textContent =
    `${m.name}: ${m.same ? "the replay matches the record" : "the replay differs"}. ${rows.join("; ")}` +
    " Scrub the timeline to look back through it.";
}

// ------------------------------------------------------------------------------ controls

// The frame shown now: the state's, which a key press may see before the timeline is redrawn.
function shownFrame() {
  const lane = viewer.lanes[0];
  return lane && lane.frame ? lane.frame.i : Number($("timeline").value);
}

function seek(index) {
  const timeline = $("timeline");
  const i = Math.max(0, Math.min(Number(timeline.max), index));
  timeline.value = i;
  send({ type: "seek", index: i });
}

function toggleRecording() {
  const button = $("record");
  if (!viewer.recorder || !viewer.recorder.recording) {
    viewer.recorder = new GifRecorder();
    viewer.recorder.start();
    button.classList.add("on");
    button.textContent = "■ stop recording";
    return;
  }
  const bytes = viewer.recorder.stop();
  button.classList.remove("on");
  button.textContent = "● record GIF";
  if (!bytes) return;
  viewer.gif = bytes;
  const link = document.createElement("a");
  link.href = URL.createObjectURL(new Blob([bytes], { type: "image/gif" }));
  link.download = `mrcap-view-${viewer.scene.name}.gif`;
  link.click();
  notice(`recorded ${viewer.recorder.frames.length} frames (${Math.round(bytes.length / 1024)} KiB)`);
}

function setPushMode(on) {
  viewer.pushMode = on;
  $("push-mode").checked = on;
  document.body.classList.toggle("push", on);
}

function setOverlay(name, on) {
  viewer.overlays[name] = on;
  $(name === "forces" ? "show-forces" : "show-wheels").checked = on;
  requestDraw();
}

function showHelp(on) { $("help").hidden = !on; }

const KEYS = {
  " ": () => $("play").click(),
  ArrowRight: () => $("step").click(),
  ".": () => $("step").click(),
  ArrowLeft: (e) => seek(shownFrame() - (e.shiftKey ? 10 : 1)),
  ",": () => seek(shownFrame() - 1),
  r: () => $("reset").click(),
  u: () => send({ type: "undo" }),
  "+": () => zoomView(1.25),
  "=": () => zoomView(1.25),
  "-": () => zoomView(0.8),
  0: () => { fitView(); requestDraw(); },
  p: () => setPushMode(!viewer.pushMode),
  f: () => setOverlay("forces", !viewer.overlays.forces),
  w: () => setOverlay("wheels", !viewer.overlays.wheels),
  g: () => toggleRecording(),
  "?": () => showHelp($("help").hidden),
  Escape: () => showHelp(false),
};

function onKey(event) {
  const typing = ["INPUT", "SELECT", "TEXTAREA"].includes(event.target.tagName) &&
    (event.target.type !== "range" || event.target.classList.contains("param-slider")) &&
    event.target.type !== "checkbox";
  if (typing && event.key !== "Escape") return;
  if ((event.ctrlKey || event.metaKey) && event.key.toLowerCase() === "z") {
    event.preventDefault();
    send({ type: "undo" });
    return;
  }
  if (event.ctrlKey || event.metaKey || event.altKey) return;
  const action = KEYS[event.key];
  if (!action) return;
  event.preventDefault();
  action(event);
}

function wire() {
  $("play").onclick = () => send({ type: viewer.playing ? "pause" : "play" });
  $("step").onclick = () => send({ type: "step", count: 1 });
  $("speed").onchange = () => send({ type: "speed", value: Number($("speed").value) });
  $("reset").onclick = () => send({ type: "reset", seed: Number($("seed").value) });
  $("undo").onclick = () => send({ type: "undo" });
  $("timeline").oninput = () => send({ type: "seek", index: Number($("timeline").value) });
  $("fit").onclick = () => { fitView(); requestDraw(); };
  $("push-mode").onchange = () => setPushMode($("push-mode").checked);
  $("show-forces").onchange = () => setOverlay("forces", $("show-forces").checked);
  $("show-wheels").onchange = () => setOverlay("wheels", $("show-wheels").checked);
  $("record").onclick = toggleRecording;
  $("help-button").onclick = () => showHelp(true);
  $("help-close").onclick = () => showHelp(false);
  $("help").onclick = (event) => { if (event.target === $("help")) showHelp(false); };
  $("solver-details").ontoggle = () => renderLog();
  $("apply-policies").onclick = () => {
    const specs = [$("policy0").value.trim()];
    if ($("policy1").value.trim()) specs.push($("policy1").value.trim());
    const s = viewer.scene;
    if ($("world").value !== s.world || $("mode").value !== s.mode ||
        $("reference").value !== s.reference) {
      send({ type: "world", value: $("world").value, mode: $("mode").value,
        reference: $("reference").value });
    }
    send({ type: "policies", specs });
  };
  $("apply-team").onclick = () => {
    sendEdit({ robots: Number($("robots").value), formation: $("formation").value });
  };
  $("add-pole").onclick = () => {
    const v = viewer.view, r = Number($("pole-radius").value) || 0.1;
    const x = v.x0 + 0.5 * (v.x1 - v.x0), y = v.y0 + 0.15 * (v.y1 - v.y0);
    sendEdit({ obstacles: viewer.scene.obstacles.concat([[x, y, r]]) });
  };
  $("disturb").onclick = () => send({ type: "disturb", dx: Number($("dx").value),
    dy: Number($("dy").value) });
  $("fail").onclick = () => send({ type: "fail", robot: Number($("fail-robot").value),
    mode: $("fail-mode").value });
  $("save").onclick = () => send({ type: "save", name: $("save-name").value.trim() });
  $("replay").onclick = () => send({ type: "replay", name: $("replay-name").value });
  window.addEventListener("keydown", onKey);
  window.addEventListener("resize", requestDraw);
  document.addEventListener("visibilitychange", requestDraw);
}

window.addEventListener("DOMContentLoaded", () => { wire(); connect(); });
