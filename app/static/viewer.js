// Viewer: regions from GET /regions, a task drawn by clicks, the answer and the mechanism.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const COLOURS = { workspace: "#a0aec0", "n+": "#2b6cb0", "n-": "#c53030", obstacle: "#1a202c" };
const T_COLOURS = ["#3182ce", "#38a169", "#805ad5", "#d53f8c", "#dd6b20", "#319795", "#b7791f", "#5a67d8", "#e53e3e"];
const state = { design: null, task: [], frames: [], timer: null, layer: null, answers: null, overlay: null, base: "" };
const REBUILD_RESOLUTION = 9; // a modest tree depth: a registered obstacle design builds in seconds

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

function label(f) {
  const p = f.properties;
  const area = p.area.toFixed(3);
  if (p.kind === "workspace") return `W workspace, area ${area}`;
  if (p.kind === "n-connected") return `${f.id} N-region, det A ${p.det_a_sign}, area ${area}`;
  if (p.kind === "obstacle") return `${f.id} obstacle ${p.index} (${p.shape}), area ${area}`;
  return `${f.id} mode ${p.working_mode}, det A ${p.det_a_sign} (${p.region}), area ${area}`;
}

function drawRegions(features) {
  const list = document.getElementById("layers");
  features.forEach((f, i) => {
    const visible = f.properties.kind !== "t-connected";
    const path = el("path", {
      d: geometryPath(f.geometry), class: "region" + (visible ? "" : " hidden"), fill: colour(f, i),
      "fill-opacity": { workspace: 0.25, obstacle: 0.8 }[f.properties.kind] || 0.35, "data-id": f.id,
    }, state.layer);
    const li = document.createElement("li");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = visible;
    box.dataset.id = f.id;
    box.addEventListener("change", () => path.classList.toggle("hidden", !box.checked));
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = colour(f, i);
    const text = document.createElement("span");
    text.textContent = label(f);
    li.append(box, sw, text);
    list.appendChild(li);
  });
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

function drawBases() {
  for (const b of state.design.bases) el("rect", { x: b[0] - 0.2, y: b[1] - 0.2, width: 0.4, height: 0.4, class: "base" }, state.layer);
}

// --- task --------------------------------------------------------------------------------
function mode() { return document.querySelector("input[name=mode]:checked").value; }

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

function drawTask() {
  state.overlay.innerHTML = "";
  state.answers.innerHTML = "";
  const m = mode();
  if (m === "polyline" && state.task.length > 1) {
    el("polyline", { points: state.task.map((p) => p.join(",")).join(" "), class: "task-line" }, state.overlay);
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
  state.task.forEach((p) => el("circle", { cx: p[0], cy: p[1], r: 0.15, class: "task-point" }, state.overlay));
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
  return { type: "circle", center: c, radius: Math.round(Math.hypot(p[0] - c[0], p[1] - c[1]) * 1000) / 1000 };
}

function designWithObstacle() {
  const d = JSON.parse(JSON.stringify(state.design));
  d.obstacles = [...(d.obstacles || []), obstacleSpec()];
  return d;
}

function exportDesign() {
  const text = JSON.stringify(designWithObstacle(), null, 2) + "\n";
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "application/json" }));
  a.download = "design.json";
  document.body.appendChild(a);
  a.click();
  a.remove();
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
    const body = { ...designWithObstacle(), resolution: REBUILD_RESOLUTION };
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
    a.witnesses.forEach((w, i) => lines.push(`point ${i}: aspect ${w.aspect}, mode ${w.working_mode}`));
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
  if (a.feasible) lines.push(`feasible in aspect ${a.aspect} (${a.region}, mode ${a.working_mode}, det A ${a.det_a_sign})`);
  else lines.push(`not feasible: ${a.diagnostics.reason}`);
  for (const m of a.modes) {
    const why = m.reason + (m.leg ? ", leg " + m.leg : "") + (m.obstacle !== undefined && m.obstacle !== null
      ? `, obstacle ${m.obstacle}, ${m.link}` : "") + (m.links ? `, ${m.links.join(" and ")}` : "");
    lines.push(m.feasible ? `mode ${m.working_mode}: tracks the whole curve`
      : `mode ${m.working_mode}: fails at t = ${m.fails_at.toFixed(6)} (${why})`);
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

function drawAnswer(url, a) {
  state.home.innerHTML = "";
  state.frames = framesOf(url, a);
  const g = el("g", { class: "answer" }, state.answers);
  for (const f of state.frames) drawLinkage(linkage(f.point, f.joints), f.via ? "via" : "ghost", g);
  if (url.endsWith("continuous")) {
    for (const m of a.modes) {
      if (m.feasible || m.fails_at === null) continue;
      const w = a.witnesses.reduce((best, x) => (Math.abs(x.t - m.fails_at) < Math.abs(best.t - m.fails_at) ? x : best));
      el("circle", { cx: w.point[0], cy: w.point[1], r: 0.12, class: "fail" }, g);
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
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  const a = await r.json();
  if (!r.ok) return show(`not accepted (${r.status}): ${a.detail}`, false);
  show(url.endsWith("point-to-point") ? explainPointToPoint(a) : explainContinuous(a), a.feasible);
  drawAnswer(url, a);
}

function play() {
  if (state.timer) clearInterval(state.timer);
  let i = 0;
  const g = el("g", { class: "current" }, state.answers);
  const step = mode() === "points" ? 700 : 120;
  state.timer = setInterval(() => {
    g.innerHTML = "";
    if (i >= state.frames.length) { clearInterval(state.timer); state.timer = null; return; }
    const f = state.frames[i++];
    drawLinkage(linkage(f.point, f.joints), f.via ? "via" : "", g);
  }, step);
}

function clearTask() {
  if (state.timer) clearInterval(state.timer);
  state.task = [];
  state.frames = [];
  document.getElementById("play").disabled = true;
  document.getElementById("result").textContent = "";
  document.getElementById("result").className = "";
  drawTask();
}

/** Fetch and draw the current design (state.base: "" for the default, else /manipulators/{id}). */
async function load() {
  const [mr, rr] = await Promise.all([fetch(state.base + "/manipulator"), fetch(state.base + "/regions")]);
  if (!mr.ok) throw new Error(await problemText(mr));
  if (!rr.ok) throw new Error(await problemText(rr));
  const [m, regions] = [await mr.json(), await rr.json()];
  state.design = m.design;
  state.svg = document.getElementById("canvas");
  state.svg.innerHTML = "";
  document.getElementById("layers").innerHTML = "";
  const [lo, hi] = m.workspace_box;
  const pad = 0.05 * Math.max(hi[0] - lo[0], hi[1] - lo[1]);
  state.svg.setAttribute("viewBox", `${lo[0] - pad} ${-hi[1] - pad} ${hi[0] - lo[0] + 2 * pad} ${hi[1] - lo[1] + 2 * pad}`);
  state.layer = el("g", { transform: "scale(1,-1)" }, state.svg);
  const obstacles = (m.design.obstacles || []).length;
  document.getElementById("design").textContent = (state.base ? `registered ${state.base.split("/").pop()}, ` : "default, ") +
    `${obstacles} obstacle(s), ${m.design.kind}: bases ${JSON.stringify(m.design.bases)}, proximal ${m.design.proximal}, distal ${m.design.distal}`;
  drawRegions(regions.features);
  drawBases();
  state.home = el("g", { class: "home" }, state.layer); // the mechanism at rest, until an answer
  drawLinkage(linkage(m.home.point, m.home.joints), "", state.home);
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
    state.task.push(toWorld(evt));
    drawTask();
  });
  document.querySelectorAll("input[name=mode]").forEach((r) => r.addEventListener("change", clearTask));
  document.getElementById("check").addEventListener("click", check);
  document.getElementById("play").addEventListener("click", play);
  document.getElementById("clear").addEventListener("click", clearTask);
  document.getElementById("export").addEventListener("click", exportDesign);
  document.getElementById("rebuild").addEventListener("click", rebuild);
  document.getElementById("design-select").addEventListener("change", (evt) =>
    switchTo(evt.target.value).catch((e) => show("could not load the design: " + e, false)));
  window.viewer = { toScreen, state, designWithObstacle };
  document.body.dataset.ready = "true";
}

main().catch((e) => show("could not load the service: " + e, false));
