// Viewer: regions from GET /regions, a task drawn by clicks, the answer and the mechanism.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const COLOURS = { workspace: "#a0aec0", "n+": "#2b6cb0", "n-": "#c53030", obstacle: "#1a202c" };
const T_COLOURS = ["#3182ce", "#38a169", "#805ad5", "#d53f8c", "#dd6b20", "#319795", "#b7791f", "#5a67d8", "#e53e3e"];
const state = { design: null, task: [], frames: [], timer: null, layer: null, answers: null, overlay: null, base: "",
  dim: 2, unit: 1, phi: 0, axis: "phi", phiBox: null, periodic: false, shown: {}, regionsUrl: null, wantRegions: null, played: [],
  playStep: null, plan: null, checked: null };
const REBUILD_RESOLUTION = 9; // a modest tree depth: a registered obstacle design builds in seconds
const REBUILD_RESOLUTION_3D = 5; // the same for a 3-DOF design's octree (32 cells per axis)

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function ringPath(ring) {
  return ring.map((p, i) => (i ? "L" : "M") + p[0] + " " + p[1]).join(" ") + " Z";
}

function geometryPath(g) {
  const polys = g.type === "Polygon" ? [g.coordinates] : g.type === "MultiPolygon" ? g.coordinates : [];
  return polys.map((rings) => rings.map(ringPath).join(" ")).join(" ");
}

function colour(f, i) {
  const p = f.properties;
  if (p.kind === "workspace") return COLOURS.workspace;
  if (p.kind === "n-connected") return COLOURS["n" + p.det_a_sign];
  if (p.kind === "obstacle") return COLOURS.obstacle;
  return T_COLOURS[i % T_COLOURS.length];
}

/** A working mode as shown: the 3-RPR's single mode is named "" (one IK solution per leg). */
const modeName = (m) => (m === "" ? '"" (the only one)' : m);

function label(f) {
  const p = f.properties;
  const area = p.area.toFixed(3) + (p.volume === undefined ? "" : ` (${p.view}), volume ${p.volume.toFixed(3)}`);
  if (p.kind === "workspace") return `W workspace, area ${area}`;
  if (p.kind === "n-connected") return `${f.id} N-region, det A ${p.det_a_sign}, area ${area}`;
  if (p.kind === "obstacle") return `${f.id} obstacle ${p.index} (${p.shape}), area ${area}`;
  return `${f.id} mode ${modeName(p.working_mode)}, det A ${p.det_a_sign} (${p.region}), area ${area}`;
}

const opacity = (f) => ({ workspace: 0.25, obstacle: 0.8 })[f.properties.kind] || 0.35;

/** A CSS colour with this opacity (the fills are translucent: a swatch shows what is drawn). */
function rgba(hex, alpha) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${n >> 16}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

/** A swatch's background: these fills stacked (last on top) over the workspace's, on the canvas' white. */
function swatchBackground(fills) {
  const top = [...fills].reverse().concat([[COLOURS.workspace, 0.25]]); // CSS lists the top layer first
  return top.map(([c, a]) => `linear-gradient(${rgba(c, a)}, ${rgba(c, a)})`).join(", ") + ", #fff";
}

function legendItem(list, swatch, text, box) {
  const li = document.createElement("li");
  const sw = document.createElement("span");
  sw.className = "swatch";
  sw.style.background = swatch;
  const t = document.createElement("span");
  t.textContent = text;
  li.append(...(box ? [box] : []), sw, t);
  list.appendChild(li);
  return li;
}

function drawRegions(features) {
  const list = document.getElementById("layers");
  state.regions.innerHTML = "";
  list.innerHTML = "";
  features.forEach((f, i) => {
    const visible = state.shown[f.id] ?? f.properties.kind !== "t-connected";
    const path = el("path", {
      d: geometryPath(f.geometry), class: "region" + (visible ? "" : " hidden"), fill: colour(f, i),
      "fill-opacity": opacity(f), "data-id": f.id,
    }, state.regions);
    const li = document.createElement("li");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = visible;
    box.dataset.id = f.id;
    box.addEventListener("change", () => {
      state.shown[f.id] = box.checked;
      path.classList.toggle("hidden", !box.checked);
    });
    const under = f.properties.kind === "workspace" ? [] : [[colour(f, i), opacity(f)]];
    legendItem(list, swatchBackground(under), label(f), box).dataset.id = f.id;
  });
  // where N-regions overlap (one position, configurations in several R_j) their fills stack
  const n = features.filter((f) => f.properties.kind === "n-connected");
  const pairs = [];
  n.forEach((a, i) => n.slice(i + 1).forEach((b) => pairs.push([a, b])));
  const kinds = new Map(pairs.map(([a, b]) => [a.properties.det_a_sign + b.properties.det_a_sign, [a, b]]));
  for (const [signs, [a, b]] of kinds) {
    const li = legendItem(list, swatchBackground([[colour(a), 0.35], [colour(b), 0.35]]),
      `overlap of N-regions (det A ${signs[0]} and ${signs[1]}): a position in both`);
    li.dataset.overlap = signs;
  }
}

// --- mechanism (five-bar: elbow j = base j + proximal j (cos q_j, sin q_j)) -----------------
function linkage(point, joints) {
  const d = state.design;
  if (!d || d.kind !== "five-bar" || !joints) return null;
  const e = d.bases.map((b, j) => [b[0] + d.proximal[j] * Math.cos(joints[j]), b[1] + d.proximal[j] * Math.sin(joints[j])]);
  return [d.bases[0], e[0], point, e[1], d.bases[1]];
}

function drawLinkage(pts, cls, parent) {
  if (!pts) return;
  el("polyline", { points: pts.map((p) => p.join(",")).join(" "), class: "link " + (cls || "") }, parent);
  for (const p of pts.slice(1, 4)) el("circle", { cx: p[0], cy: p[1], r: 0.12, class: "joint" }, parent);
}

/** The Delta's legs seen from above: e_i = (cos g_i, sin g_i) (base_angles, default 0, 120, 240 deg). */
function legDirections(d) {
  const g = d.base_angles || [0, (2 * Math.PI) / 3, (4 * Math.PI) / 3];
  return g.map((t) => [Math.cos(t), Math.sin(t)]);
}

/** The base joints (xy): a planar design's bases, the Delta's A_i = R e_i. */
function basePoints(d) {
  return d.kind === "delta" ? legDirections(d).map(([c, s]) => [d.base_radius * c, d.base_radius * s]) : d.bases;
}

function drawBases() {
  const h = state.dim === 3 ? px(5) : 0.2;
  for (const b of basePoints(state.design)) el("rect", { x: b[0] - h, y: b[1] - h, width: 2 * h, height: 2 * h, class: "base" }, state.layer);
}

// --- mechanism (3-DOF: B_i = (x, y) + R(phi) c_i; 3-RRR elbow E_i = A_i + a_i (cos theta_i, sin theta_i)) --
/** The points to draw from a pose and the API's joints (forward placement only, no IK here). */
function platformPoints(pose, joints) {
  const d = state.design;
  if (d.kind === "delta") { // top view: E_i = A_i + a cos(theta_i) e_i, B_i = P + r e_i (z dropped)
    const e = legDirections(d);
    const A = basePoints(d);
    const E = e.map(([c, s], i) => [A[i][0] + d.proximal * Math.cos(joints[i]) * c, A[i][1] + d.proximal * Math.cos(joints[i]) * s]);
    return { A, E, B: e.map(([c, s]) => [pose[0] + d.platform_radius * c, pose[1] + d.platform_radius * s]) };
  }
  const [x, y, phi] = pose;
  const c = Math.cos(phi);
  const s = Math.sin(phi);
  const B = d.platform.map(([u, v]) => [x + c * u - s * v, y + s * u + c * v]);
  const E = d.kind === "3-RRR"
    ? d.bases.map((a, i) => [a[0] + d.proximal[i] * Math.cos(joints[i]), a[1] + d.proximal[i] * Math.sin(joints[i])])
    : null;
  return { A: d.bases, E, B };
}

const xy = (p) => p[0] + "," + p[1];

/** Legs (polyline.leg: A_i, [E_i,] B_i) and the platform triangle B_1B_2B_3, in one group; a
 * Delta's also in the side view (the same group's twin there). */
function drawPlatform(pose, joints, cls, parent) {
  if (!joints) return null;
  const g = drawLegs(platformPoints(pose, joints), pose, joints, cls, parent, state.layer);
  if (state.design.kind === "delta" && state.side) drawLegs(sidePoints(pose, joints), pose, joints, cls, sideOf(parent), state.side.layer);
  return g;
}

function drawLegs(p, pose, joints, cls, parent, layer) {
  const g = el("g", { class: "mech3 " + (cls || ""), "data-pose": JSON.stringify(pose), "data-joints": JSON.stringify(joints) }, parent);
  el("polygon", { points: p.B.map(xy).join(" "), class: "platform" }, g);
  p.A.forEach((a, i) => {
    const leg = p.E ? [a, p.E[i], p.B[i]] : [a, p.B[i]];
    el("polyline", { points: leg.map(xy).join(" "), class: "link leg", "data-leg": i + 1 }, g);
    for (const q of leg.slice(1)) el("circle", { cx: q[0], cy: q[1], r: px(3.5, layer), class: "joint" }, g);
  });
  return g;
}

// --- the Delta's side view (xz): the top view's groups have twins there ---------------------
/** The Delta seen from the side (x, z): A_i = R e_i at z = 0, E_i = A_i + a (cos theta_i e_i - sin theta_i z),
 * B_i = P + r e_i (y dropped; the platform, horizontal, is seen edge-on). */
function sidePoints(pose, joints) {
  const d = state.design;
  const e = legDirections(d);
  const A = e.map(([c]) => [d.base_radius * c, 0]);
  const E = e.map(([c], i) => [A[i][0] + d.proximal * Math.cos(joints[i]) * c, -d.proximal * Math.sin(joints[i])]);
  return { A, E, B: e.map(([c]) => [pose[0] + d.platform_radius * c, pose[2]]) };
}

/** The side view's twin of a top-view group (made on first use, inside its parent's twin). */
function sideOf(g) {
  if (g === state.layer) return state.side.layer;
  if (!g.sideTwin || !g.sideTwin.isConnected) g.sideTwin = el("g", { class: g.getAttribute("class") || "" }, sideOf(g.parentNode));
  return g.sideTwin;
}

/** Empty a group of the top view, and its side-view twin. */
function clearGroup(g) {
  g.innerHTML = "";
  if (g.sideTwin) g.sideTwin.innerHTML = "";
}

/** The side view's extent: the top view's x range; z from the workspace box's and the elbows' (|z| <= a) to the base. */
function sideBox(m, lo, hi) {
  const a = m.design.proximal;
  return [[lo[0], Math.min(m.workspace_box[0][2], -a)], [hi[0], Math.max(m.workspace_box[1][2], a, 0)]];
}

function setupSide(m, lo, hi) {
  const svg = document.getElementById("side");
  svg.innerHTML = "";
  state.side = null;
  document.body.classList.toggle("delta", m.design.kind === "delta");
  if (m.design.kind !== "delta") return;
  const [slo, shi] = sideBox(m, lo, hi);
  const pad = 0.15 * Math.max(shi[0] - slo[0], shi[1] - slo[1]); // a narrow view: room for the z labels
  svg.setAttribute("viewBox", `${slo[0] - pad} ${-shi[1] - pad} ${shi[0] - slo[0] + 2 * pad} ${shi[1] - slo[1] + 2 * pad}`);
  const layer = el("g", { transform: "scale(1,-1)" }, svg);
  state.side = { svg, layer, labels: el("g", { class: "labels" }, svg), tickPixels: 50 }; // a narrow view
  el("line", { x1: slo[0], y1: 0, x2: shi[0], y2: 0, class: "base-plane" }, layer);
  state.side.level = el("line", { x1: slo[0], y1: state.phi, x2: shi[0], y2: state.phi, class: "slice-level" }, layer);
  drawAxes(slo, shi, state.side);
  const h = px(5, layer);
  for (const [c] of legDirections(m.design)) {
    el("rect", { x: m.design.base_radius * c - h, y: -h, width: 2 * h, height: 2 * h, class: "base" }, layer);
  }
  label2d(slo[0], shi[1], "side view (x, z)", "view-label", 4, -14, state.side.labels, layer);
}

function drawMechanism(point, joints, cls, parent) {
  if (state.dim === 3) return drawPlatform(point, joints, cls, parent);
  return drawLinkage(linkage(point, joints), cls, parent);
}

// --- task --------------------------------------------------------------------------------
function mode() { return document.querySelector("input[name=mode]:checked").value; }

/** A clicked or entered position as a task point: a pose at the slider's phi for a 3-DOF design. */
function taskPoint(p) {
  return state.dim === 3 ? [p[0], p[1], p.length > 2 ? p[2] : Math.round(state.phi * 1e6) / 1e6] : p;
}

function toWorld(evt) {
  const pt = state.svg.createSVGPoint();
  pt.x = evt.clientX;
  pt.y = evt.clientY;
  const p = pt.matrixTransform(state.layer.getScreenCTM().inverse());
  return [Math.round(p.x * 1000) / 1000, Math.round(p.y * 1000) / 1000];
}

function toScreen(x, y) {
  const pt = state.svg.createSVGPoint();
  pt.x = x;
  pt.y = y;
  const p = pt.matrixTransform(state.layer.getScreenCTM());
  return [p.x, p.y];
}

function arcSpec() {
  const [c, s, e] = state.task;
  const radius = Math.hypot(s[0] - c[0], s[1] - c[1]);
  const a0 = Math.atan2(s[1] - c[1], s[0] - c[0]);
  let a1 = Math.atan2(e[1] - c[1], e[0] - c[0]);
  if (a1 <= a0) a1 += 2 * Math.PI; // counter-clockwise from start to end
  return { type: "arc", center: c, radius, start_angle: a0, end_angle: a1 };
}

/** World length of `n` screen pixels in a view's layer (the canvas scales the workspace to fit). */
function px(n, layer) {
  const ctm = (layer || state.layer).getScreenCTM();
  return ctm && ctm.a ? n / ctm.a : n * state.unit * 0.02;
}

/** Text at world (x, y), upright (the world layer is flipped), offset by (dx, dy) screen pixels. */
function label2d(x, y, text, cls, dx, dy, parent, layer) {
  const u = (n) => px(n, layer);
  const t = el("text", { x: x + u(dx), y: -y - u(dy), class: cls, "font-size": u(13), "stroke-width": u(3) },
    parent || state.labels); // sizes in world units: text ignores non-scaling strokes
  t.textContent = text;
  return t;
}

/** Ticks at a round step (1, 2 or 5 times a power of ten) about every `every` px (default 80). */
function ticks(lo, hi, layer, every) {
  const raw = px(every || 80, layer);
  const p = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((k) => k * p).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(Math.round(v / step) * step);
  return { step, values: out };
}

/** x and y axes along the bottom and left of a view (the top view's, or the Delta's side view:
 * x and z), ticks labelled in the design's units. */
function drawAxes(lo, hi, view) {
  const layer = view ? view.layer : state.layer;
  const labels = view ? view.labels : state.labels;
  const g = el("g", { class: "axes" }, layer);
  const x0 = lo[0];
  const y0 = lo[1];
  el("line", { x1: lo[0], y1: y0, x2: hi[0], y2: y0, class: "axis" }, g);
  el("line", { x1: x0, y1: lo[1], x2: x0, y2: hi[1], class: "axis" }, g);
  const tx = ticks(lo[0], hi[0], layer, view && view.tickPixels);
  for (const v of tx.values) {
    el("line", { x1: v, y1: y0, x2: v, y2: y0 + px(5, layer), class: "tick" }, g);
    label2d(v, y0, String(+v.toPrecision(6)), "tick-label x", 0, -16, labels, layer).dataset.value = v;
  }
  const ty = ticks(lo[1], hi[1], layer, view && view.tickPixels);
  for (const v of ty.values) {
    el("line", { x1: x0, y1: v, x2: x0 + px(5, layer), y2: v, class: "tick" }, g);
    label2d(x0, v, String(+v.toPrecision(6)), "tick-label y", -8, -4, labels, layer).dataset.value = v;
  }
  return g;
}

function drawTask() {
  state.overlay.innerHTML = "";
  clearGroup(state.answers);
  state.labels.querySelectorAll(".task-label").forEach((t) => t.remove());
  const m = mode();
  if (m === "polyline" && state.task.length > 1) {
    el("polyline", { points: state.task.map(xy).join(" "), class: "task-line" }, state.overlay);
  }
  if (m === "arc" && state.task.length === 3) {
    const a = arcSpec();
    const n = 64;
    const pts = [];
    for (let i = 0; i <= n; i++) {
      const t = a.start_angle + (i / n) * (a.end_angle - a.start_angle);
      pts.push([a.center[0] + a.radius * Math.cos(t), a.center[1] + a.radius * Math.sin(t)]);
    }
    el("polyline", { points: pts.map((p) => p.join(",")).join(" "), class: "task-line" }, state.overlay);
  }
  if (m === "obstacle" && state.task.length === 2) {
    const o = obstacleSpec();
    el("circle", { cx: o.center[0], cy: o.center[1], r: o.radius, class: "new-obstacle" }, state.overlay);
  }
  state.task.forEach((p, i) => {
    el("circle", { cx: p[0], cy: p[1], r: px(6), class: "task-point", "data-index": i }, state.overlay);
    label2d(p[0], p[1], String(i), "task-label", 8, 8).dataset.index = i; // "point i" of the answer
  });
  if (state.side) { // a Delta's task poses seen from the side too: (x, z)
    const g = sideOf(state.overlay);
    g.innerHTML = "";
    state.task.forEach((p, i) => el("circle", { cx: p[0], cy: p[2], r: px(5, state.side.layer), class: "task-point",
      "data-index": i }, g));
  }
  const info = document.getElementById("task-info");
  const drawn = m === "obstacle" && state.task.length === 2;
  document.getElementById("export").disabled = !drawn;
  document.getElementById("rebuild").disabled = !drawn || state.building;
  if (m === "obstacle") {
    info.textContent = state.task.length === 2 ? "Rebuild with obstacle registers the design with the service. " +
      "Without a server key: " + REBUILD : "Click the obstacle's centre, then a point on its circle.";
    return;
  }
  const need = m === "points" ? "at least 1 point" : m === "polyline" ? "at least 2 vertices" : "3 clicks: centre, start, end";
  info.textContent = `${state.task.length} point(s) placed (${need}).`;
}

// --- a drawn circle obstacle: the design with it, to rebuild the model from (CLI step) -------
const REBUILD = "Export the design, then rebuild and restart the service with it: " +
  "python -m app build --design design.json; FEASIBILITY_MANIPULATOR=design.json python -m app serve";

function obstacleSpec() {
  const [c, p] = state.task;
  const radius = Math.round(Math.hypot(p[0] - c[0], p[1] - c[1]) * 1000) / 1000;
  return { type: "circle", center: [c[0], c[1]], radius }; // a 3-DOF click is a pose: its (x, y)
}

function designWithObstacle() {
  const d = JSON.parse(JSON.stringify(state.design));
  d.obstacles = [...(d.obstacles || []), obstacleSpec()];
  return d;
}

function save(text, name, type) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type }));
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
}

function exportDesign() {
  const text = JSON.stringify(designWithObstacle(), null, 2) + "\n";
  save(text, "design.json", "application/json");
  state.exported = text;
}

// --- rebuild through design registration: POST /manipulators, poll, switch to it ------------
function buildStatus(text, ok) {
  const b = document.getElementById("build-status");
  b.textContent = text;
  b.className = ok ? "ok" : "no";
}

async function problemText(r) {
  try {
    const p = await r.json();
    return `not accepted (${r.status}): ${p.detail}`;
  } catch (e) {
    return `not accepted (${r.status})`;
  }
}

const sleep = (ms) => new Promise((done) => setTimeout(done, ms));

async function rebuild() {
  state.building = true;
  drawTask();
  try {
    const resolution = state.dim === 3 ? REBUILD_RESOLUTION_3D : REBUILD_RESOLUTION;
    const body = { ...designWithObstacle(), resolution };
    buildStatus("registering the design...", true);
    const r = await fetch("/manipulators", { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
    if (!r.ok) {
      const why = await problemText(r);
      return buildStatus(r.status === 401 ? `${why}\nWithout the key: ${REBUILD}` : why, false);
    }
    let entry = await r.json();
    const where = r.headers.get("Location") || `/manipulators/${entry.id}`;
    while (entry.status === "queued" || entry.status === "building") {
      const pct = entry.progress === null || entry.progress === undefined ? "" : ` ${Math.round(100 * entry.progress)}%`;
      buildStatus(`design ${entry.id}: ${entry.status}${pct}`, true);
      await sleep(400);
      const g = await fetch(where);
      if (!g.ok) return buildStatus(await problemText(g), false);
      entry = await g.json();
    }
    if (entry.status !== "ready") return buildStatus(`design ${entry.id}: build failed: ${entry.reason}`, false);
    buildStatus(`design ${entry.id}: ready`, true);
    await listDesigns(entry.id);
    await switchTo(entry.id);
  } catch (e) {
    buildStatus("rebuild failed: " + e, false);
  } finally {
    state.building = false;
    drawTask();
  }
}

/** The design select: the default design, then every ready registered one. */
async function listDesigns(selected) {
  const sel = document.getElementById("design-select");
  const r = await fetch("/manipulators");
  const list = r.ok ? (await r.json()).manipulators : [];
  sel.innerHTML = "";
  const add = (value, text) => {
    const o = document.createElement("option");
    o.value = value;
    o.textContent = text;
    sel.appendChild(o);
  };
  add("", "default design");
  for (const e of list) {
    if (e.default || e.status !== "ready") continue;
    const n = (e.design.obstacles || []).length;
    add(e.id, `${e.id} (${e.design.kind}, ${n} obstacle(s), depth ${e.resolution})`);
  }
  sel.value = selected || "";
}

async function switchTo(id) {
  document.getElementById("design-select").value = id;
  state.base = id ? `/manipulators/${id}` : "";
  clearTask();
  await load();
}

function request() {
  const m = mode();
  const b = state.base;
  if (m === "points") return [b + "/feasible/point-to-point", { points: state.task }];
  if (m === "polyline" && state.dim === 3 && state.task.length === 2) {
    return [b + "/feasible/continuous", { curve: { type: "segment", start: state.task[0], end: state.task[1] }, samples: 41 }];
  }
  if (m === "polyline") return [b + "/feasible/continuous", { curve: { type: "polyline", points: state.task }, samples: 41 }];
  return [b + "/feasible/continuous", { curve: arcSpec(), samples: 41 }];
}

// --- answers -----------------------------------------------------------------------------
function show(text, ok) {
  const r = document.getElementById("result");
  r.textContent = text;
  r.className = ok ? "ok" : "no";
}

function explainPointToPoint(a) {
  if (a.feasible) {
    const lines = [`feasible in ${a.region}: ${a.total_branch_changes} branch change(s)`];
    a.witnesses.forEach((w, i) => lines.push(`point ${i}: aspect ${w.aspect}, mode ${modeName(w.working_mode)}`));
    a.branch_changes.forEach((p) => p.changes.forEach((c) =>
      lines.push(`between ${p.from_index} and ${p.to_index}: leg ${c.leg} ${c.from} to ${c.to}`)));
    return lines.join("\n");
  }
  const d = a.diagnostics;
  const lines = [`not feasible: ${d.reason}`];
  if (d.outside_workspace.length) lines.push(`outside the workspace: point(s) ${d.outside_workspace.join(", ")}`);
  d.regions_per_point.forEach((r, i) => lines.push(`point ${i}: in ${r.length ? r.join(", ") : "no N-region"}`));
  lines.push(`longest feasible prefix: ${d.longest_feasible_prefix} point(s)`);
  return lines.join("\n");
}

function explainContinuous(a) {
  const lines = [];
  if (a.feasible) lines.push(`feasible in aspect ${a.aspect} (${a.region}, mode ${modeName(a.working_mode)}, det A ${a.det_a_sign})`);
  else lines.push(`not feasible: ${a.diagnostics.reason}`);
  for (const m of a.modes) {
    const why = m.reason + (m.leg ? ", leg " + m.leg : "") + (m.obstacle !== undefined && m.obstacle !== null
      ? `, obstacle ${m.obstacle}, ${m.link}` : "") + (m.links ? `, ${m.links.join(" and ")}` : "");
    lines.push(m.feasible ? `mode ${modeName(m.working_mode)}: tracks the whole curve`
      : `mode ${modeName(m.working_mode)}: fails at t = ${m.fails_at.toFixed(6)} (${why})`);
  }
  if (!a.feasible && a.pieces.length) {
    lines.push("pieces: " + a.pieces.map((p) => `${p.aspect} [${p.t_start.toFixed(3)}, ${p.t_end.toFixed(3)}]`).join(", "));
    a.reconfigurations.forEach((r) => lines.push(
      `stop at t = ${r.t.toFixed(3)}: ${r.from_aspect} to ${r.to_aspect} ${r.possible ? "possible" : "impossible (different R_j)"}`));
  }
  return lines.join("\n");
}

function framesOf(url, a) {
  const frames = [];
  if (url.endsWith("point-to-point")) {
    a.witnesses.forEach((w, i) => {
      frames.push({ point: w.point, joints: w.joints, via: false });
      const pair = a.branch_changes[i];
      if (pair) pair.changes.forEach((c) => frames.push({ point: c.via.point, joints: c.via.joints, via: true }));
    });
  } else {
    a.witnesses.filter((w) => w.joints).forEach((w) => frames.push({ point: w.point, joints: w.joints, via: false }));
  }
  return frames;
}

/** An infeasible point-to-point task still has a configuration per reachable point: each one's,
 * as a one-point task answers it (its aspect and N-region), to draw and step through. */
async function pointConfigurations(a) {
  const out = [];
  for (const [i, p] of state.task.entries()) {
    if (a.diagnostics.outside_workspace.includes(i)) continue;
    const r = await fetch(state.base + "/feasible/point-to-point", { method: "POST",
      headers: { "content-type": "application/json" }, body: JSON.stringify({ points: [p] }) });
    const one = r.ok ? await r.json() : null;
    if (one && one.feasible) out.push({ ...one.witnesses[0], index: i, region: one.region });
  }
  return out;
}

function drawAnswer(url, a) {
  clearGroup(state.home);
  state.frames = framesOf(url, a);
  const g = el("g", { class: "answer" }, state.answers);
  // a 3-DOF platform hides what is under it: along a curve, ghosts at about 9 of its samples (Play shows all)
  const every = state.dim === 3 && url.endsWith("continuous") ? Math.ceil(state.frames.length / 8) : 1;
  state.frames.forEach((f, i) => {
    if (i % every === 0 || i === state.frames.length - 1) drawMechanism(f.point, f.joints, f.via ? "via" : "ghost", g);
  });
  if (url.endsWith("continuous")) {
    for (const m of a.modes) {
      if (m.feasible || m.fails_at === null) continue;
      const w = a.witnesses.reduce((best, x) => (Math.abs(x.t - m.fails_at) < Math.abs(best.t - m.fails_at) ? x : best));
      el("circle", { cx: w.point[0], cy: w.point[1], r: px(5), class: "fail" }, g);
    }
  }
  document.getElementById("play").disabled = state.frames.length === 0;
}

async function check() {
  if (mode() === "obstacle") return show(REBUILD, true);
  if (!state.task.length) return show("place some points first", false);
  if (mode() === "arc" && state.task.length !== 3) return show("an arc needs 3 clicks: centre, start, end", false);
  const [url, body] = request();
  drawTask();
  show("checking...", true);
  state.plan = null;
  state.checked = null;
  planButtons(false);
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  let a = await r.json();
  if (!r.ok) return show(`not accepted (${r.status}): ${a.detail}`, false);
  const p2p = url.endsWith("point-to-point");
  if (p2p && !a.feasible) {
    const each = await pointConfigurations(a);
    a = { ...a, witnesses: each, branch_changes: [] }; // drawn one by one: no motion joins them
    const lines = each.map((w) => `point ${w.index}: configuration ${modeName(w.working_mode)}, det A ${w.det_a_sign} ` +
      `in ${w.aspect} (${w.region})`);
    show(explainPointToPoint({ ...a, feasible: false }) + (lines.length ? "\n" + lines.join("\n") +
      "\nPlay steps through these configurations (no motion joins them)" : ""), false);
    a.diagnostics.outside_workspace.forEach((i) => {
      const [x, y] = state.task[i];
      el("path", { d: `M${x - px(7)} ${y - px(7)} L${x + px(7)} ${y + px(7)} M${x - px(7)} ${y + px(7)} L${x + px(7)} ${y - px(7)}`,
        class: "outside", "data-index": i }, state.overlay);
    });
  } else {
    show(p2p ? explainPointToPoint(a) : explainContinuous(a), a.feasible);
  }
  state.checked = { request: [url, body], feasible: a.feasible };
  planButtons(a.feasible);
  drawAnswer(url, a);
}

function planButtons(on) {
  for (const id of ["plan-json", "plan-csv"]) document.getElementById(id).disabled = !on;
  document.getElementById("plan-info").textContent = on ? "Play animates the motion plan" : "";
}

// --- motion plans: the answer's "how", fetched with the request's `plan` field ---------------
const PLAN_FRAMES = 150; // frames of a plan's animation, evenly spaced in time (plus its stops)
const PLAN_SECONDS = 8; // a plan plays in real time, or faster to last at most this long

/** The plan of the last feasible answer (asked for once: the same request with `plan`), or null. */
async function fetchPlan() {
  if (state.plan) return state.plan;
  if (!state.checked || !state.checked.feasible) return null;
  const [url, body] = state.checked.request;
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" },
    body: JSON.stringify({ ...body, plan: {} }) });
  const a = await r.json();
  if (!r.ok) return show(`no plan (${r.status}): ${a.detail}`, false), null;
  if (!a.plan) return show("no plan: " + (a.diagnostics.plan_unavailable || a.diagnostics.reason), false), null;
  state.plan = a.plan;
  document.getElementById("plan-info").textContent =
    `plan: ${a.plan.points.length} points, ${a.plan.duration.toFixed(2)} s (joint speed 1, acceleration 2)`;
  return a.plan;
}

/** Frames of a plan: its points at PLAN_FRAMES even steps of time, every task point, and both
 * points of each mode change (`via`: the transition configuration, where the branch flips). */
function planFrames(plan) {
  const pts = plan.points;
  const n = pts.length;
  const keep = new Set([0, n - 1]);
  let j = 0;
  for (let k = 1; k < PLAN_FRAMES; k++) {
    const t = (plan.duration * k) / PLAN_FRAMES;
    while (j + 1 < n && pts[j + 1].time_from_start <= t) j++;
    keep.add(j);
  }
  const via = (i) => (i > 0 && pts[i - 1].working_mode !== pts[i].working_mode) ||
    (i + 1 < n && pts[i + 1].working_mode !== pts[i].working_mode);
  pts.forEach((p, i) => (p.task_point !== null || via(i)) && keep.add(i));
  return [...keep].sort((a, b) => a - b).map((i) => ({ index: i, point: pts[i].pose, joints: pts[i].positions,
    via: via(i), task: pts[i].task_point, time: pts[i].time_from_start }));
}

function downloadPlan(kind) {
  fetchPlan().then((plan) => {
    if (!plan) return;
    if (kind === "json") return save(JSON.stringify(plan) + "\n", "plan.json", "application/json");
    const rows = [["time_from_start", ...plan.joint_names].join(",")];
    for (const p of plan.points) rows.push([p.time_from_start, ...p.positions].join(","));
    save(rows.join("\n") + "\n", "plan.csv", "text/csv");
  });
}

/** Play: a feasible answer's plan, in time (joints and mechanism, drawn from the plan's own
 * positions); an infeasible one's configurations one by one (no motion joins them). */
async function play() {
  if (state.timer) clearInterval(state.timer);
  const plan = await fetchPlan();
  const frames = plan ? planFrames(plan) : state.frames;
  const real = plan ? (1000 * Math.min(plan.duration, PLAN_SECONDS)) / Math.max(frames.length, 1) : 0;
  const step = state.playStep || (plan ? Math.max(real, 15) : mode() === "points" ? 700 : 120);
  let i = 0;
  const g = el("g", { class: "current" }, state.answers);
  state.played = [];
  document.body.dataset.playing = "true";
  state.timer = setInterval(() => {
    clearGroup(g);
    if (i >= frames.length) {
      clearInterval(state.timer);
      state.timer = null;
      document.body.dataset.playing = "false";
      return;
    }
    const f = frames[i++];
    if (state.dim === 3) setPhi(f.point[2]); // the slider (and the slice) follow the pose
    const drawn = drawMechanism(f.point, f.joints, f.via ? "via" : "", g);
    const frame = { pose: f.point, joints: f.joints, via: f.via, phi: state.phi, index: f.index, task: f.task };
    if (drawn && state.dim === 3) {
      frame.legs = [...drawn.querySelectorAll("polyline.leg")].map((l) => l.getAttribute("points"));
      frame.platform = drawn.querySelector("polygon.platform").getAttribute("points");
    }
    const side = state.side && g.sideTwin && g.sideTwin.querySelector("g.mech3");
    if (side) {
      frame.side = { legs: [...side.querySelectorAll("polyline.leg")].map((l) => l.getAttribute("points")),
        platform: side.querySelector("polygon.platform").getAttribute("points") };
    }
    const link = g.querySelector("polyline.link");
    if (link && state.dim === 2) frame.linkage = link.getAttribute("points");
    state.played.push(frame);
  }, step);
}

// --- orientation (3-DOF): the phi slider, its slice, the projection ------------------------
/** phi in the design's orientation box (modulo 2 pi when periodic), as the service reads it. */
function wrapPhi(phi) {
  const [lo, hi] = state.phiBox;
  if (!state.periodic) return Math.min(hi, Math.max(lo, phi));
  if (lo <= phi && phi < hi) return phi; // as given: wrapping would add rounding
  const w = hi - lo;
  let r = (phi - lo) % w;
  if (r < 0) r += w;
  return lo + r;
}

function setPhi(phi) {
  state.phi = wrapPhi(phi);
  document.getElementById("phi").value = state.phi;
  document.getElementById("phi-value").textContent = state.axis === "phi"
    ? `${state.phi.toFixed(4)} rad (${((state.phi * 180) / Math.PI).toFixed(2)} deg)` + (state.periodic ? ", periodic" : "")
    : `${state.phi.toFixed(4)}`; // the Delta's height z
  if (state.side) for (const k of ["y1", "y2"]) state.side.level.setAttribute(k, state.phi);
  if (!document.getElementById("projection").checked) loadRegions();
}

function regionsQuery() {
  if (state.dim !== 3) return "";
  return document.getElementById("projection").checked ? "?projection=xy" : `?${state.axis}=${state.phi}`;
}

/** Fetch and draw the regions for the current view; the latest wanted view wins, one fetch at a time. */
async function loadRegions() {
  state.wantRegions = state.base + "/regions" + regionsQuery();
  if (state.regionsBusy) return;
  state.regionsBusy = true;
  try {
    while (state.wantRegions !== state.regionsUrl) {
      const url = state.wantRegions;
      const r = await fetch(url);
      if (!r.ok) {
        show("could not load the regions: " + (await problemText(r)), false);
        break;
      }
      const features = (await r.json()).features;
      if (url !== state.wantRegions) continue; // the view moved on while this one was fetched
      drawRegions(features);
      state.regionsUrl = url;
      document.body.dataset.regions = url;
    }
  } finally {
    state.regionsBusy = false;
  }
}

function addPose() {
  const text = document.getElementById("pose-input").value;
  const v = text.split(/[\s,]+/).filter((t) => t).map(Number);
  if (!(v.length === 2 || v.length === 3) || v.some((t) => !Number.isFinite(t))) return show("a pose is x, y[, phi]: numbers", false);
  if (mode() === "arc" || mode() === "obstacle") return show("poses are for points and polylines", false);
  state.task.push(taskPoint(v));
  if (v.length === 3) setPhi(v[2]);
  drawTask();
}

function setupOrientation(m) {
  const box = document.getElementById("orientation");
  state.dim = m.pose ? m.pose.dim : 2;
  box.hidden = state.dim !== 3;
  document.body.classList.toggle("dim3", state.dim === 3);
  const [lo, hi] = m.workspace_box;
  state.unit = state.dim === 3 ? Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 80 : 1;
  if (state.dim !== 3) return;
  state.axis = m.pose.axes[2]; // phi, or the Delta's z: the slider's coordinate and query name
  document.getElementById("slider-name").textContent = state.axis;
  if (mode() === "arc" || mode() === "obstacle") document.querySelector("input[name=mode][value=points]").checked = true;
  state.phiBox = [lo[2], hi[2]];
  state.periodic = !!m.pose.periodic[2];
  const slider = document.getElementById("phi");
  slider.min = lo[2];
  slider.max = hi[2];
  document.getElementById("projection").checked = true; // the service's default view, until the slider moves
  state.phi = m.home.point[2];
  setPhi(state.phi);
}

function clearTask() {
  if (state.timer) clearInterval(state.timer);
  state.task = [];
  state.frames = [];
  state.plan = null;
  state.checked = null;
  planButtons(false);
  document.getElementById("play").disabled = true;
  document.getElementById("result").textContent = "";
  document.getElementById("result").className = "";
  drawTask();
}

/** The drawn extent: the workspace box; for a 3-DOF design the platform's points at any
 * orientation about it (|c_i| from the frame's origin), the bases and (3-RRR) the elbows' reach. */
function viewBox(m) {
  const [lo, hi] = m.workspace_box.map((c) => c.slice(0, 2));
  if (!m.pose || m.pose.dim !== 3) return [lo, hi];
  const d = m.design;
  const reach = d.kind === "delta" ? d.platform_radius : Math.max(...d.platform.map(([u, v]) => Math.hypot(u, v)));
  for (const k of [0, 1]) {
    lo[k] -= reach;
    hi[k] += reach;
  }
  basePoints(d).forEach((a, i) => {
    const r = d.kind === "delta" ? d.proximal : d.proximal ? d.proximal[i] : 0;
    for (const k of [0, 1]) {
      lo[k] = Math.min(lo[k], a[k] - r);
      hi[k] = Math.max(hi[k], a[k] + r);
    }
  });
  return [lo, hi];
}

/** Fetch and draw the current design (state.base: "" for the default, else /manipulators/{id}). */
async function load() {
  const [mr, rr] = await Promise.all([fetch(state.base + "/manipulator"), fetch(state.base + "/regions")]);
  if (!mr.ok) throw new Error(await problemText(mr));
  if (!rr.ok) throw new Error(await problemText(rr));
  const [m, regions] = [await mr.json(), await rr.json()];
  state.design = m.design;
  state.regionsUrl = state.wantRegions = state.base + "/regions";
  state.shown = {};
  state.svg = document.getElementById("canvas");
  state.svg.innerHTML = "";
  document.getElementById("layers").innerHTML = "";
  const [lo, hi] = viewBox(m);
  const pad = 0.08 * Math.max(hi[0] - lo[0], hi[1] - lo[1]); // room for the axes' labels
  state.svg.setAttribute("viewBox", `${lo[0] - pad} ${-hi[1] - pad} ${hi[0] - lo[0] + 2 * pad} ${hi[1] - lo[1] + 2 * pad}`);
  state.layer = el("g", { transform: "scale(1,-1)" }, state.svg);
  const obstacles = (m.design.obstacles || []).length;
  const d = m.design;
  const legs = d.kind === "3-RPR" ? `platform ${JSON.stringify(d.platform)}, leg limits ${JSON.stringify(d.leg_limits)}`
    : d.kind === "3-RRR" ? `platform ${JSON.stringify(d.platform)}, proximal ${d.proximal}, distal ${d.distal}`
      : d.kind === "delta" ? `platform radius ${d.platform_radius}, proximal ${d.proximal}, distal ${d.distal} (top and side views)`
        : `proximal ${d.proximal}, distal ${d.distal}`;
  const header = document.getElementById("design");
  const bases = d.kind === "delta" ? `base radius ${d.base_radius}` : `bases ${JSON.stringify(d.bases)}`;
  header.textContent = (state.base ? `registered ${state.base.split("/").pop()}, ` : "default, ") +
    `${obstacles} obstacle(s), ${d.kind}: ${bases}, ${legs}`;
  header.title = header.textContent; // shown whole on hover: the header keeps one line
  state.regions = el("g", { class: "regions" }, state.layer);
  state.labels = el("g", { class: "labels" }, state.svg); // upright text, outside the flipped layer
  setupOrientation(m);
  setupSide(m, lo, hi);
  drawRegions(regions.features);
  drawAxes(lo, hi);
  document.body.dataset.regions = state.regionsUrl;
  drawBases();
  state.home = el("g", { class: "home" }, state.layer); // the mechanism at rest, until an answer
  drawMechanism(m.home.point, m.home.joints, "", state.home);
  state.answers = el("g", {}, state.layer); // mechanism drawings, beneath the task
  state.overlay = el("g", {}, state.layer);
  document.body.dataset.design = state.base ? state.base.split("/").pop() : "default";
}

async function main() {
  await load();
  await listDesigns("");
  state.svg.addEventListener("click", (evt) => {
    if (mode() === "arc" && state.task.length >= 3) state.task = [];
    if (mode() === "obstacle" && state.task.length >= 2) state.task = [];
    state.task.push(taskPoint(toWorld(evt)));
    drawTask();
  });
  document.querySelectorAll("input[name=mode]").forEach((r) => r.addEventListener("change", clearTask));
  document.getElementById("check").addEventListener("click", check);
  document.getElementById("play").addEventListener("click", play);
  document.getElementById("plan-json").addEventListener("click", () => downloadPlan("json"));
  document.getElementById("plan-csv").addEventListener("click", () => downloadPlan("csv"));
  document.getElementById("clear").addEventListener("click", clearTask);
  document.getElementById("export").addEventListener("click", exportDesign);
  document.getElementById("rebuild").addEventListener("click", rebuild);
  document.getElementById("phi").addEventListener("input", (evt) => {
    document.getElementById("projection").checked = false; // moving the slider asks for its slice
    setPhi(Number(evt.target.value));
  });
  document.getElementById("projection").addEventListener("change", loadRegions);
  document.getElementById("add-pose").addEventListener("click", addPose);
  document.getElementById("pose-input").addEventListener("keydown", (evt) => evt.key === "Enter" && addPose());
  document.getElementById("design-select").addEventListener("change", (evt) =>
    switchTo(evt.target.value).catch((e) => show("could not load the design: " + e, false)));
  window.viewer = { toScreen, state, designWithObstacle, setPhi, px };
  document.body.dataset.ready = "true";
}

main().catch((e) => show("could not load the service: " + e, false));
