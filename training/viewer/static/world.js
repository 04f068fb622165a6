// The viewer's world panels: the view (fit, zoom, pan), drawing a lane's frame to scale, and
// the mouse (drag the start, the goal or a pole; pan; push the payload). Reads viewer.*.
"use strict";

const PLAN = "#9333ea";
const PUSH = "#0f766e";
const FORCE = "#db2777";
const WHEEL = ["#15803d", "#a16207"];  // forward, backward

// ------------------------------------------------------------------------------ the view

// World bounds [m] that show the start, the goal and every pole with its safety radius.
function layoutBounds(s) {
  const xs = [s.start[0], s.goal[0]], ys = [s.start[1], s.goal[1]];
  for (const [x, y, r] of s.obstacles) {
    const reach = r + s.safety_radius;
    xs.push(x - reach, x + reach);
    ys.push(y - reach, y + reach);
  }
  const margin = Math.max(1.0, 0.6 * Math.hypot(s.payload[0], s.payload[1]) + 0.5);
  return {
    x0: Math.min(...xs) - margin, x1: Math.max(...xs) + margin,
    y0: Math.min(...ys) - margin, y1: Math.max(...ys) + margin,
  };
}

// Fit the view to the layout and size each panel to its aspect (within bounds).
function fitView() {
  const v = layoutBounds(viewer.scene);
  viewer.view = v;
  viewer.zoomed = false;
  for (const canvas of document.querySelectorAll("#panels canvas")) {
    const height = canvas.clientWidth * (v.y1 - v.y0) / (v.x1 - v.x0);
    canvas.style.height = `${Math.round(Math.min(560, Math.max(240, height)))}px`;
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

// Zoom by `factor` (> 1 closer) about the world point (x, y) [m], the view's centre by default.
function zoomView(factor, x, y) {
  const v = viewer.view;
  if (!v) return;
  if (x === undefined) { x = (v.x0 + v.x1) / 2; y = (v.y0 + v.y1) / 2; }
  const span = (v.x1 - v.x0) / factor;
  if (span < 0.2 || span > 2000) return;
  viewer.view = {
    x0: x - (x - v.x0) / factor, x1: x + (v.x1 - x) / factor,
    y0: y - (y - v.y0) / factor, y1: y + (v.y1 - y) / factor,
  };
  viewer.zoomed = true;
  requestDraw();
}

function panView(dx, dy) {
  const v = viewer.view;
  viewer.view = { x0: v.x0 - dx, x1: v.x1 - dx, y0: v.y0 - dy, y1: v.y1 - dy };
  viewer.zoomed = true;
  requestDraw();
}

// A round grid step [m] at least `pixels` apart at this scale: 1 m unless zoomed far.
function gridStep(scale, pixels) {
  for (const step of [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100]) {
    if (step * scale >= pixels && step >= 1) return step;
    if (step * scale >= pixels * 4) return step;
  }
  return 100;
}

// ------------------------------------------------------------------------------ drawing

function box(ctx, t, x, y, heading, length, width) {
  const [cx, cy] = t.px(x, y);
  ctx.save();
  ctx.translate(cx, cy);
  ctx.rotate(-heading);
  ctx.beginPath();
  ctx.rect((-length / 2) * t.scale, (-width / 2) * t.scale, length * t.scale, width * t.scale);
  ctx.restore();
}

function polyline(ctx, t, points) {
  ctx.beginPath();
  points.forEach(([x, y], k) => {
    const [px, py] = t.px(x, y);
    if (k) ctx.lineTo(px, py); else ctx.moveTo(px, py);
  });
}

function drawGround(ctx, t, ratio) {
  const s = viewer.scene, canvas = ctx.canvas;
  const [x0, y1] = t.world(0, 0), [x1, y0] = t.world(canvas.width, canvas.height);
  const step = gridStep(t.scale, 12 * ratio);
  ctx.lineWidth = ratio;
  ctx.strokeStyle = "#eee";
  ctx.beginPath();
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    const [px] = t.px(x, 0); ctx.moveTo(px, 0); ctx.lineTo(px, canvas.height);
  }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    const [, py] = t.px(0, y); ctx.moveTo(0, py); ctx.lineTo(canvas.width, py);
  }
  ctx.stroke();
  if (step !== 1) {
    ctx.fillStyle = "#999";
    ctx.font = `${10 * ratio}px system-ui, sans-serif`;
    ctx.fillText(`grid ${step} m`, 6 * ratio, canvas.height - 6 * ratio);
  }
  // reference: the straight line the planner starts from
  ctx.setLineDash([6 * ratio, 4 * ratio]);
  ctx.strokeStyle = "#999";
  polyline(ctx, t, [s.start, s.goal]);
  ctx.stroke();
  ctx.strokeStyle = "#b3261e";
  for (const [x, y, r] of s.obstacles) {
    const [px, py] = t.px(x, y);
    ctx.beginPath(); ctx.arc(px, py, (r + s.safety_radius) * t.scale, 0, 2 * Math.PI); ctx.stroke();
  }
  ctx.setLineDash([]);
  ctx.fillStyle = "#333";
  for (const [x, y, r] of s.obstacles) {
    const [px, py] = t.px(x, y);
    ctx.beginPath(); ctx.arc(px, py, Math.max(r * t.scale, 3 * ratio), 0, 2 * Math.PI); ctx.fill();
  }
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
}

function drawTeam(ctx, t, ratio, lane, f) {
  const s = viewer.scene;
  const [x, y, heading] = f.payload;
  ctx.fillStyle = "rgba(120, 90, 40, 0.25)";
  ctx.strokeStyle = "#7a5a28";
  ctx.lineWidth = ratio;
  box(ctx, t, x, y, heading, s.payload[0], s.payload[1]);
  ctx.fill(); ctx.stroke();
  for (let k = 0; k < f.alive.length; k++) {
    const rx = f.robots[3 * k], ry = f.robots[3 * k + 1], rh = f.robots[3 * k + 2];
    ctx.fillStyle = f.alive[k] ? LANE_COLORS[lane] : "#aaa";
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

// Per-robot overlays: the joint force (a ring growing with it, and its value) and the
// commanded wheel speeds (a bar per wheel along the heading, full length at the limit).
function drawOverlays(ctx, t, ratio, f) {
  const s = viewer.scene;
  ctx.font = `${10 * ratio}px system-ui, sans-serif`;
  ctx.textAlign = "left";
  ctx.textBaseline = "bottom";
  for (let k = 0; k < f.alive.length; k++) {
    const rx = f.robots[3 * k], ry = f.robots[3 * k + 1], rh = f.robots[3 * k + 2];
    const [px, py] = t.px(rx, ry);
    if (viewer.overlays.forces && f.joint_force) {
      const force = f.joint_force[k] || 0;
      ctx.strokeStyle = FORCE;
      ctx.lineWidth = 1.5 * ratio;
      ctx.beginPath(); ctx.arc(px, py, (4 + 2 * Math.sqrt(force)) * ratio, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.fillStyle = FORCE;
      ctx.fillText(`${force.toFixed(1)} N`, px + 6 * ratio, py - 6 * ratio);
    }
    if (viewer.overlays.wheels && f.wheels) {
      const reach = 0.6 * s.robot[0] * t.scale, side = 0.5 * s.robot[1] * t.scale;
      const c = Math.cos(rh), sn = Math.sin(rh);
      ctx.lineWidth = 3 * ratio;
      for (const [w, sign] of [[f.wheels[2 * k], 1], [f.wheels[2 * k + 1], -1]]) {
        const u = Math.max(-1, Math.min(1, w / s.max_wheel_speed));
        const bx = px - sn * side * sign, by = py - c * side * sign;  // left (+1) / right (-1)
        ctx.strokeStyle = WHEEL[u >= 0 ? 0 : 1];
        ctx.beginPath(); ctx.moveTo(bx, by);
        ctx.lineTo(bx + c * reach * u, by - sn * reach * u);
        ctx.stroke();
      }
    }
  }
}

function drawWorld(canvas, lane) {
  const ratio = sizeCanvas(canvas);
  const ctx = canvas.getContext("2d");
  const t = transform(canvas);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  drawGround(ctx, t, ratio);
  const state = viewer.lanes[lane];
  const path = state ? pathUpTo(lane, state.frame.i, state.path) : [];
  ctx.lineWidth = 2 * ratio;
  ctx.strokeStyle = LANE_COLORS[lane];
  if (path.length > 1) { polyline(ctx, t, path); ctx.stroke(); }
  if (!state) return;
  const f = state.frame;
  if (f.plan) {
    ctx.strokeStyle = PLAN;
    ctx.fillStyle = PLAN;
    ctx.lineWidth = 2 * ratio;
    polyline(ctx, t, f.plan);
    ctx.stroke();
    for (const [x, y] of f.plan) {
      const [px, py] = t.px(x, y);
      ctx.beginPath(); ctx.arc(px, py, 2.5 * ratio, 0, 2 * Math.PI); ctx.fill();
    }
  }
  drawTeam(ctx, t, ratio, lane, f);
  if (viewer.overlays.forces || viewer.overlays.wheels) drawOverlays(ctx, t, ratio, f);
  const d = viewer.drag;
  if (d && d.kind === "push" && d.to) {
    const [ax, ay] = t.px(f.payload[0], f.payload[1]);
    const [bx, by] = t.px(f.payload[0] + d.to[0] - d.from[0], f.payload[1] + d.to[1] - d.from[1]);
    ctx.strokeStyle = PUSH;
    ctx.lineWidth = 3 * ratio;
    ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(bx, by); ctx.stroke();
    ctx.beginPath(); ctx.arc(bx, by, 4 * ratio, 0, 2 * Math.PI); ctx.fillStyle = PUSH; ctx.fill();
  }
}

// The executed centroid path of lane `lane` up to frame `index` [m]: from the plot rows,
// or the path a scrub reply carried; thinned to at most about 2000 points.
function pathUpTo(lane, index, given) {
  const rows = viewer.series[lane] || [];
  let points;
  if (rows.length > index) points = rows.slice(0, index + 1).map((r) => [r.x, r.y]);
  else points = given || rows.map((r) => [r.x, r.y]);
  if (points.length <= 2000) return points;
  const stride = Math.ceil(points.length / 2000);
  const out = points.filter((_, k) => k % stride === 0);
  out.push(points[points.length - 1]);
  return out;
}

// ------------------------------------------------------------------------------ the mouse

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

function attachMouse(canvas) {
  canvas.addEventListener("mousedown", (event) => {
    if (!viewer.scene || event.button !== 0) return;
    const [px, py] = canvasPoint(canvas, event);
    const t = transform(canvas);
    const here = t.world(px, py);
    if (viewer.pushMode) {
      viewer.drag = { kind: "push", canvas, from: here, to: here };
      return;
    }
    if (event.shiftKey) {
      const r = Number($("pole-radius").value) || 0.1;
      sendEdit({ obstacles: viewer.scene.obstacles.concat([[here[0], here[1], r]]) });
      return;
    }
    viewer.drag = handleAt(canvas, px, py) || { kind: "pan", last: here };
    viewer.drag.canvas = canvas;
    if (viewer.drag.kind === "pan") canvas.classList.add("panning");
  });
  canvas.addEventListener("dblclick", (event) => {
    const [px, py] = canvasPoint(canvas, event);
    const hit = handleAt(canvas, px, py);
    if (hit && hit.kind === "pole") {
      sendEdit({ obstacles: viewer.scene.obstacles.filter((_, i) => i !== hit.index) });
    }
  });
  canvas.addEventListener("wheel", (event) => {
    if (!viewer.view) return;
    event.preventDefault();
    const [px, py] = canvasPoint(canvas, event);
    const [x, y] = transform(canvas).world(px, py);
    zoomView(Math.pow(1.0015, -event.deltaY), x, y);
  }, { passive: false });
}

window.addEventListener("mousemove", (event) => {
  const d = viewer.drag;
  if (!d) return;
  const [px, py] = canvasPoint(d.canvas, event);
  const [x, y] = transform(d.canvas).world(px, py);
  const s = viewer.scene;
  d.moved = true;
  if (d.kind === "pan") panView(x - d.last[0], y - d.last[1]);  // d.last stays under the pointer
  else if (d.kind === "push") d.to = [x, y];
  else if (d.kind === "pole") s.obstacles[d.index] = [x, y, s.obstacles[d.index][2]];
  else s[d.kind] = [x, y, s[d.kind][2] || 0];
  requestDraw();
});

window.addEventListener("mouseup", () => {
  const d = viewer.drag;
  viewer.drag = null;
  if (!d) return;
  d.canvas.classList.remove("panning");
  if (!d.moved || d.kind === "pan") return;
  const s = viewer.scene;
  if (d.kind === "push") {
    const gain = Number($("push-gain").value) || 0;
    const impulse = [gain * (d.to[0] - d.from[0]), gain * (d.to[1] - d.from[1])];
    if (Math.hypot(...impulse) > 0) send({ type: "disturb", impulse });
    requestDraw();
  } else if (d.kind === "pole") sendEdit({ obstacles: s.obstacles });
  else sendEdit({ [d.kind]: s[d.kind].slice(0, 2) });
});

// The page coordinates of world point (x, y) [m] in lane `lane`'s panel (for scripted use).
viewer.screenPoint = (lane, x, y) => {
  const canvas = $(`world${lane}`);
  const rect = canvas.getBoundingClientRect();
  const [px, py] = transform(canvas).px(x, y);
  const ratio = canvas.width / rect.width;
  return [rect.left + px / ratio, rect.top + py / ratio];
};
