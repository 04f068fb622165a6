// The mrcap viewer page: draws what the server's session sends and sends back what the user does.
// Every message is plain JSON over one WebSocket (training/viewer/session.py lists them).
"use strict";

const COLORS = ["#1f5fbf", "#c2410c"];
const PLAN = "#9333ea";
const PLOTS = [
  ["distance", "distance to goal [m]"],
  ["formation_error", "inter-robot error [m]"],
  ["peak_force", "peak joint force [N]"],
  ["solve_ms", "solve time per replan [ms]"],
];
const $ = (id) => document.getElementById(id);

const viewer = {
  ws: null, scene: null, lanes: [], paths: [], series: [], updates: 0, frames: 0,
  errors: [], playing: false, episode: -1, drag: null, view: null, replayed: null,
};
window.viewer = viewer;

// ------------------------------------------------------------------------------ connection

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${scheme}://${location.host}/ws`);
  viewer.ws = ws;
  ws.onopen = () => {
    $("connection").textContent = "connected";
    send({ type: "hello" });
    send({ type: "files" });
  };
  ws.onmessage = (event) => receive(JSON.parse(event.data));
  ws.onclose = () => { $("connection").textContent = "disconnected (reload the page)"; };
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
    const row = $(`row-${viewer.pendingParam}`);
    if (row) row.classList.add("bad");
  }
}

function notice(text) { $("notice").textContent = text; }

// ------------------------------------------------------------------------------ scene

function setScene(s) {
  const fresh = s.episode !== viewer.episode;
  viewer.scene = s;
  if (fresh) {
    viewer.episode = s.episode;
    viewer.paths = s.policies.map(() => []);
    viewer.series = s.policies.map(() => []);
    viewer.lanes = [];
    $("error").textContent = "";
    viewer.pendingParam = null;
  }
  $("scene-name").textContent = `${s.name}: ${s.n_robots} robots, ${s.world} world, seed ${s.seed}`;
  $("seed").value = s.seed;
  $("robots").value = s.n_robots;
  $("world").value = s.world;
  $("mode").value = s.mode;
  $("reference").value = s.reference;
  $("policy0").value = s.policies[0];
  $("policy1").value = s.policies[1] || "";
  $("speed").value = String(s.speed);
  fillSelect($("formation"), s.formations.concat(s.formation === "custom" ? ["custom"] : []),
    s.formation);
  $("policy-names").innerHTML = s.known_policies.map((n) => `<option value="${n}">`).join("");
  $("events").innerHTML = s.events.map((e) => `<li>${escapeHtml(e)}</li>`).join("");
  buildPanels(s.policies);
  fitView();
  buildParams(s.params);
  drawAll();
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
    return;
  }
  panels.innerHTML = "";
  policies.forEach((p, i) => {
    const div = document.createElement("div");
    div.className = "panel";
    div.innerHTML = `<h3><span class="name" style="color:${COLORS[i]}">${escapeHtml(p)}</span>` +
      `<span id="status${i}" class="status">ready</span></h3><canvas id="world${i}"></canvas>`;
    panels.appendChild(div);
    attachEditing(div.querySelector("canvas"));
  });
  const plots = $("plots");
  if (!plots.children.length) {
    PLOTS.forEach(([key]) => {
      const c = document.createElement("canvas");
      c.id = `plot-${key}`;
      plots.appendChild(c);
    });
  }
}

function buildParams(rows) {
  const body = $("params").querySelector("tbody");
  body.innerHTML = "";
  const shown = viewer.scene.policies.some((p) => p.startsWith("mpc"));
  for (const r of rows) {
    if (r.section === "mpc" && !shown) continue;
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
      const show = (v) => (typeof v === "number" ? String(Number(v.toPrecision(6))) : String(v));
      input.value = Array.isArray(r.value) ? r.value.map(show).join(", ") : show(r.value);
    }
    input.id = `param-${r.key}`;
    input.title = r.doc;
    input.addEventListener("change", () => sendParam(r, input.value));
    cell.appendChild(input);
    const unit = document.createElement("td");
    unit.textContent = r.unit || (r.kind === "int" ? "count" : "—");
    unit.className = "muted";
    tr.append(name, cell, unit);
    body.appendChild(tr);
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

// ------------------------------------------------------------------------------ frames

function setFrames(m) {
  viewer.playing = m.playing;
  $("play").textContent = m.playing ? "❚❚ pause" : "▶ play";
  let count = 0;
  m.lanes.forEach((lane, i) => {
    const f = lane.frame;
    const previous = viewer.lanes[i];
    viewer.lanes[i] = { frame: f, count: lane.count, policy: lane.policy };
    count = Math.max(count, lane.count);
    if (m.seek) viewer.paths[i] = lane.path;
    else {
      if (previous && previous.count > lane.count) { viewer.paths[i] = []; viewer.series[i] = []; }
      if (!previous || previous.frame.i !== f.i) viewer.paths[i].push(f.payload.slice(0, 2));
      for (const [t, distance, error, force, solve] of lane.rows) {
        viewer.series[i].push({ t, distance, formation_error: error, peak_force: force,
          solve_ms: solve });
      }
    }
    const status = $(`status${i}`);
    if (status) {
      const word = f.status === "running" ? (m.playing ? "running" : "paused") : f.status;
      status.textContent = `${word} · t = ${f.t.toFixed(1)} s · ${f.distance.toFixed(3)} m to goal`;
      status.className = `status ${f.status}`;
    }
  });
  if (!m.seek) viewer.updates += 1;
  viewer.frames += 1;
  const timeline = $("timeline");
  timeline.max = Math.max(0, count - 1);
  const first = viewer.lanes[0] && viewer.lanes[0].frame;
  if (first) {
    if (!m.seek) timeline.value = first.i;
    $("clock").textContent = `t = ${first.t.toFixed(1)} s`;
  }
  drawAll();
}

// ------------------------------------------------------------------------------ drawing

function fitView() {
  const s = viewer.scene;
  const xs = [s.start[0], s.goal[0]], ys = [s.start[1], s.goal[1]];
  for (const [x, y, r] of s.obstacles) { xs.push(x - r, x + r); ys.push(y - r, y + r); }
  const margin = Math.max(1.0, 0.6 * Math.hypot(s.payload[0], s.payload[1]) + 0.5);
  const v = {
    x0: Math.min(...xs) - margin, x1: Math.max(...xs) + margin,
    y0: Math.min(...ys) - margin, y1: Math.max(...ys) + margin,
  };
  viewer.view = v;
  // each panel as tall as the world's aspect asks, within bounds
  for (const canvas of document.querySelectorAll("#panels canvas")) {
    const height = canvas.clientWidth * (v.y1 - v.y0) / (v.x1 - v.x0);
    canvas.style.height = `${Math.round(Math.min(560, Math.max(220, height)))}px`;
  }
}

function transform(canvas) {
  const v = viewer.view;
  const w = canvas.width, h = canvas.height;
  const scale = Math.min(w / (v.x1 - v.x0), h / (v.y1 - v.y0));
  const ox = (w - scale * (v.x1 - v.x0)) / 2, oy = (h - scale * (v.y1 - v.y0)) / 2;
  return {
    scale,
    px: (x, y) => [ox + (x - v.x0) * scale, h - oy - (y - v.y0) * scale],
    world: (px, py) => [v.x0 + (px - ox) / scale, v.y0 + (h - oy - py) / scale],
  };
}

function sizeCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * ratio), h = Math.round(canvas.clientHeight * ratio);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return ratio;
}

function drawAll() {
  if (!viewer.scene || !viewer.view) return;
  viewer.scene.policies.forEach((_, i) => {
    const canvas = $(`world${i}`);
    if (canvas) drawWorld(canvas, i);
  });
  drawPlots();
}

function box(ctx, t, x, y, heading, length, width) {
  const [cx, cy] = t.px(x, y);
  ctx.save();
  ctx.translate(cx, cy);
  ctx.rotate(-heading);
  ctx.beginPath();
  ctx.rect((-length / 2) * t.scale, (-width / 2) * t.scale, length * t.scale, width * t.scale);
  ctx.restore();
}

function line(ctx, t, points) {
  ctx.beginPath();
  points.forEach(([x, y], k) => {
    const [px, py] = t.px(x, y);
    if (k) ctx.lineTo(px, py); else ctx.moveTo(px, py);
  });
}

function drawWorld(canvas, lane) {
  const ratio = sizeCanvas(canvas);
  const ctx = canvas.getContext("2d");
  const s = viewer.scene, t = transform(canvas), v = viewer.view;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.lineWidth = ratio;
  ctx.strokeStyle = "#eee";
  for (let x = Math.ceil(v.x0); x <= v.x1; x++) line(ctx, t, [[x, v.y0], [x, v.y1]]), ctx.stroke();
  for (let y = Math.ceil(v.y0); y <= v.y1; y++) line(ctx, t, [[v.x0, y], [v.x1, y]]), ctx.stroke();
  // reference: the straight line the planner starts from
  ctx.setLineDash([6 * ratio, 4 * ratio]);
  ctx.strokeStyle = "#999";
  line(ctx, t, [s.start, s.goal]);
  ctx.stroke();
  // poles and their safety radii
  for (const [x, y, r] of s.obstacles) {
    const [px, py] = t.px(x, y);
    ctx.strokeStyle = "#b3261e";
    ctx.beginPath();
    ctx.arc(px, py, (r + s.safety_radius) * t.scale, 0, 2 * Math.PI);
    ctx.stroke();
  }
  ctx.setLineDash([]);
  for (const [x, y, r] of s.obstacles) {
    const [px, py] = t.px(x, y);
    ctx.fillStyle = "#333";
    ctx.beginPath();
    ctx.arc(px, py, Math.max(r * t.scale, 3 * ratio), 0, 2 * Math.PI);
    ctx.fill();
  }
  // start and goal
  const [sx, sy] = t.px(s.start[0], s.start[1]);
  ctx.fillStyle = "#187a2f";
  ctx.beginPath(); ctx.arc(sx, sy, 6 * ratio, 0, 2 * Math.PI); ctx.fill();
  const [gx, gy] = t.px(s.goal[0], s.goal[1]);
  ctx.strokeStyle = "#d00"; ctx.lineWidth = 2.5 * ratio;
  ctx.beginPath();
  ctx.moveTo(gx - 7 * ratio, gy - 7 * ratio); ctx.lineTo(gx + 7 * ratio, gy + 7 * ratio);
  ctx.moveTo(gx + 7 * ratio, gy - 7 * ratio); ctx.lineTo(gx - 7 * ratio, gy + 7 * ratio);
  ctx.stroke();
  ctx.beginPath(); ctx.arc(gx, gy, Math.max(s.goal_tolerance * t.scale, 2), 0, 2 * Math.PI);
  ctx.stroke();
  const state = viewer.lanes[lane];
  // executed path
  ctx.lineWidth = 2 * ratio;
  ctx.strokeStyle = COLORS[lane];
  if (viewer.paths[lane] && viewer.paths[lane].length > 1) {
    line(ctx, t, viewer.paths[lane]);
    ctx.stroke();
  }
  if (!state) return;
  const f = state.frame;
  // the current plan
  if (f.plan) {
    ctx.strokeStyle = PLAN;
    ctx.fillStyle = PLAN;
    line(ctx, t, f.plan);
    ctx.stroke();
    for (const [x, y] of f.plan) {
      const [px, py] = t.px(x, y);
      ctx.beginPath(); ctx.arc(px, py, 2.5 * ratio, 0, 2 * Math.PI); ctx.fill();
    }
  }
  // payload and robots
  const [x, y, heading] = f.payload;
  ctx.fillStyle = "rgba(120, 90, 40, 0.25)";
  ctx.strokeStyle = "#7a5a28";
  ctx.lineWidth = ratio;
  box(ctx, t, x, y, heading, s.payload[0], s.payload[1]);
  ctx.fill(); ctx.stroke();
  for (let k = 0; k < f.alive.length; k++) {
    const rx = f.robots[3 * k], ry = f.robots[3 * k + 1], rh = f.robots[3 * k + 2];
    ctx.fillStyle = f.alive[k] ? COLORS[lane] : "#aaa";
    box(ctx, t, rx, ry, rh, s.robot[0], s.robot[1]);
    ctx.fill();
    const [px, py] = t.px(rx, ry);
    ctx.strokeStyle = "#fff";
    ctx.beginPath(); ctx.moveTo(px, py);
    ctx.lineTo(px + Math.cos(rh) * s.robot[0] * 0.5 * t.scale,
      py - Math.sin(rh) * s.robot[0] * 0.5 * t.scale);
    ctx.stroke();
  }
  const [cx, cy] = t.px(x, y);
  ctx.fillStyle = "#000";
  ctx.beginPath(); ctx.arc(cx, cy, 2.5 * ratio, 0, 2 * Math.PI); ctx.fill();
}

function drawPlots() {
  const cursor = viewer.lanes[0] ? viewer.lanes[0].frame.t : null;
  for (const [key, title] of PLOTS) {
    const canvas = $(`plot-${key}`);
    if (!canvas) continue;
    const ratio = sizeCanvas(canvas);
    const ctx = canvas.getContext("2d");
    const w = canvas.width, h = canvas.height, pad = 28 * ratio;
    ctx.clearRect(0, 0, w, h);
    let tmax = 1e-9, vmax = 1e-9;
    viewer.series.forEach((rows) => rows.forEach((f) => {
      tmax = Math.max(tmax, f.t);
      if (f[key] !== null && Number.isFinite(f[key])) vmax = Math.max(vmax, f[key]);
    }));
    ctx.fillStyle = "#333";
    ctx.font = `${11 * ratio}px system-ui, sans-serif`;
    ctx.fillText(title, pad, 12 * ratio);
    ctx.fillStyle = "#777";
    ctx.fillText(vmax.toPrecision(3), 2 * ratio, pad);
    ctx.fillText("0", 2 * ratio, h - pad);
    ctx.fillText(`${tmax.toFixed(0)} s`, w - 40 * ratio, h - 6 * ratio);
    ctx.strokeStyle = "#ccc";
    ctx.strokeRect(pad, pad, w - 2 * pad, h - 2 * pad);
    const X = (tt) => pad + (tt / tmax) * (w - 2 * pad);
    const Y = (vv) => h - pad - (vv / vmax) * (h - 2 * pad);
    viewer.series.forEach((rows, i) => {
      ctx.strokeStyle = COLORS[i];
      ctx.fillStyle = COLORS[i];
      ctx.lineWidth = 1.5 * ratio;
      if (key === "solve_ms") {
        rows.forEach((f) => {
          if (f[key] !== null) ctx.fillRect(X(f.t) - ratio, Y(f[key]) - ratio, 3 * ratio, 3 * ratio);
        });
      } else {
        ctx.beginPath();
        rows.forEach((f, k) => (k ? ctx.lineTo(X(f.t), Y(f[key])) : ctx.moveTo(X(f.t), Y(f[key]))));
        ctx.stroke();
      }
      ctx.fillText(viewer.scene.policies[i], w - 120 * ratio, (14 + 12 * i) * ratio + pad);
    });
    if (cursor !== null) {
      ctx.strokeStyle = "#999";
      ctx.beginPath(); ctx.moveTo(X(cursor), pad); ctx.lineTo(X(cursor), h - pad); ctx.stroke();
    }
  }
}

// ------------------------------------------------------------------------------ editing

function canvasPoint(canvas, event) {
  const rect = canvas.getBoundingClientRect();
  const ratio = canvas.width / rect.width;
  return [(event.clientX - rect.left) * ratio, (event.clientY - rect.top) * ratio];
}

function handleAt(canvas, px, py) {
  const s = viewer.scene, t = transform(canvas);
  const reach = 12 * (window.devicePixelRatio || 1);
  const near = (x, y) => Math.hypot(t.px(x, y)[0] - px, t.px(x, y)[1] - py) <= reach;
  if (near(s.start[0], s.start[1])) return { kind: "start" };
  if (near(s.goal[0], s.goal[1])) return { kind: "goal" };
  for (let i = s.obstacles.length - 1; i >= 0; i--) {
    const [x, y, r] = s.obstacles[i];
    const [ox, oy] = t.px(x, y);
    if (Math.hypot(ox - px, oy - py) <= Math.max(reach, r * t.scale)) return { kind: "pole", index: i };
  }
  return null;
}

// The page coordinates of world point (x, y) [m] in lane `lane`'s panel (for scripted use).
viewer.screenPoint = (lane, x, y) => {
  const canvas = $(`world${lane}`);
  const rect = canvas.getBoundingClientRect();
  const [px, py] = transform(canvas).px(x, y);
  const ratio = canvas.width / rect.width;
  return [rect.left + px / ratio, rect.top + py / ratio];
};

function sendLayout(fields) { send({ type: "edit", ...fields }); }

function attachEditing(canvas) {
  canvas.addEventListener("mousedown", (event) => {
    if (!viewer.scene) return;
    const [px, py] = canvasPoint(canvas, event);
    const t = transform(canvas);
    if (event.shiftKey) {
      const [x, y] = t.world(px, py);
      const r = Number($("pole-radius").value) || 0.1;
      sendLayout({ obstacles: viewer.scene.obstacles.concat([[x, y, r]]) });
      return;
    }
    viewer.drag = handleAt(canvas, px, py);
    if (viewer.drag) viewer.drag.canvas = canvas;
  });
  canvas.addEventListener("dblclick", (event) => {
    const [px, py] = canvasPoint(canvas, event);
    const hit = handleAt(canvas, px, py);
    if (hit && hit.kind === "pole") {
      sendLayout({ obstacles: viewer.scene.obstacles.filter((_, i) => i !== hit.index) });
    }
  });
}

window.addEventListener("mousemove", (event) => {
  const d = viewer.drag;
  if (!d) return;
  const [px, py] = canvasPoint(d.canvas, event);
  const [x, y] = transform(d.canvas).world(px, py);
  const s = viewer.scene;
  d.moved = true;
  if (d.kind === "pole") s.obstacles[d.index] = [x, y, s.obstacles[d.index][2]];
  else s[d.kind] = [x, y, s[d.kind][2] || 0];
  drawAll();
});

window.addEventListener("mouseup", () => {
  const d = viewer.drag;
  viewer.drag = null;
  if (!d || !d.moved) return;
  const s = viewer.scene;
  if (d.kind === "pole") sendLayout({ obstacles: s.obstacles });
  else sendLayout({ [d.kind]: s[d.kind].slice(0, 2) });
});

// ------------------------------------------------------------------------------ files

function setFiles(names) {
  const results = names.filter((n) => n.toLowerCase().endsWith(".json"));
  fillSelect($("replay-name"), results, results[0] || "");
}

function setReplayed(m) {
  viewer.replayed = m;
  const rows = m.rows.map((r) => `${r.key}: recorded ${r.recorded}, replayed ${r.replayed}`);
  $("replay-result").textContent =
    `${m.name}: ${m.same ? "the replay matches the record" : "the replay differs"}. ${rows.join("; ")}`;
}

// ------------------------------------------------------------------------------ controls

function wire() {
  $("play").onclick = () => send({ type: viewer.playing ? "pause" : "play" });
  $("step").onclick = () => send({ type: "step", count: 1 });
  $("speed").onchange = () => send({ type: "speed", value: Number($("speed").value) });
  $("reset").onclick = () => send({ type: "reset", seed: Number($("seed").value) });
  $("timeline").oninput = () => send({ type: "seek", index: Number($("timeline").value) });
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
    sendLayout({ robots: Number($("robots").value), formation: $("formation").value });
  };
  $("add-pole").onclick = () => {
    const v = viewer.view, r = Number($("pole-radius").value) || 0.1;
    const x = v.x0 + 0.5 * (v.x1 - v.x0), y = v.y0 + 0.15 * (v.y1 - v.y0);
    sendLayout({ obstacles: viewer.scene.obstacles.concat([[x, y, r]]) });
  };
  $("disturb").onclick = () => send({ type: "disturb", dx: Number($("dx").value),
    dy: Number($("dy").value) });
  $("fail").onclick = () => send({ type: "fail", robot: Number($("fail-robot").value),
    mode: $("fail-mode").value });
  $("save").onclick = () => send({ type: "save", name: $("save-name").value.trim() });
  $("replay").onclick = () => send({ type: "replay", name: $("replay-name").value });
  window.addEventListener("keydown", (event) => {
    if (event.key === " " && event.target === document.body) {
      event.preventDefault();
      $("play").click();
    }
  });
  window.addEventListener("resize", drawAll);
}

wire();
connect();
