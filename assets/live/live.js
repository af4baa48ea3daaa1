// nsp live: the page of `nsp live` (docs/live.md). It draws the frames the
// server sends over /ws and drives the simulation through /api/control.
"use strict";
const token = new URLSearchParams(location.search).get("token");
const auth = token ? { Authorization: "Bearer " + token } : {};
const STAGE_COLORS = { net_input: "#1f77b4", inhibition: "#d62728", activation: "#2ca02c",
  output: "#000", depression: "#9467bd", average: "#ff7f0e", refractory: "#8c564b" };

// What the tests read: the last frame, how many came, the client id.
const nsp = (window.nsp = { frames: 0, last: null, client: null, state: null, view: {} });
const $ = (id) => document.getElementById(id);

function say(text, error) {
  const m = $("message");
  m.textContent = text;
  m.className = error ? "error" : "";
}

async function api(path, body) {
  const opt = body === undefined ? { headers: auth }
    : { method: "POST", headers: { ...auth, "Content-Type": "application/json" }, body: JSON.stringify(body) };
  const r = await fetch(path, opt);
  const v = await r.json().catch(() => ({ error: "not JSON (" + r.status + ")" }));
  if (!r.ok) throw new Error(v.error || r.statusText);
  return v;
}

async function control(body, note) {
  try {
    const v = await api("/api/control", body);
    say(note ? note(v) : body.action + ": ok");
    return v;
  } catch (e) {
    say(body.action + ": " + e.message, true);
  }
}

// ---- area panels ----------------------------------------------------------
const panels = {};

function cellSize(area) {
  const [h, w] = area.shape;
  const base = Math.max(3, Math.min(14, Math.floor(220 / Math.max(w, h))));
  return nsp.view[area.name].big ? base * 2 : base;
}

function makePanel(area, stages) {
  const v = (nsp.view[area.name] = { stage: "output", hidden: false, big: false });
  const div = document.createElement("div");
  div.className = "panel";
  div.dataset.area = area.name;
  const title = document.createElement("div");
  title.className = "title";
  const name = document.createElement("span");
  name.textContent = area.name;
  const sel = document.createElement("select");
  sel.className = "stage";
  for (const s of stages) sel.add(new Option(s, s, s === "output", s === "output"));
  sel.onchange = () => { v.stage = sel.value; sendView(); };
  const hide = button("hide", () => {
    v.hidden = !v.hidden;
    div.classList.toggle("hidden", v.hidden);
    hide.textContent = v.hidden ? "show" : "hide";
    sendView();
  });
  hide.className = "hide";
  const big = button("enlarge", () => { v.big = !v.big; big.textContent = v.big ? "shrink" : "enlarge"; resize(area); });
  const release = button("release", () => control({ action: "release", area: area.name }));
  const cyc = document.createElement("label");
  cyc.title = "cycling: the area's node updates";
  const cb = document.createElement("input");
  cb.type = "checkbox";
  cb.className = "cycling";
  cb.checked = area.cycling !== false;
  cb.onchange = () => control({ action: "cycling", area: area.name, on: cb.checked });
  cyc.append(cb, "cycling");
  title.append(name, sel, hide, big, release, cyc);
  const canvas = document.createElement("canvas");
  const range = document.createElement("div");
  range.className = "range";
  div.append(title, canvas, range);
  $("panels").append(div);
  panels[area.name] = { area, div, canvas, range };
  resize(area);
  attachMouse(area, canvas);
}

function button(text, onclick) {
  const b = document.createElement("button");
  b.textContent = text;
  b.onclick = onclick;
  return b;
}

function resize(area) {
  const p = panels[area.name];
  const c = cellSize(area);
  p.canvas.width = area.shape[1] * c;
  p.canvas.height = area.shape[0] * c;
  if (p.lastValues) drawArea(area.name, p.lastValues);
}

function nodeAt(area, canvas, ev) {
  const c = cellSize(area);
  const r = canvas.getBoundingClientRect();
  const x = Math.floor((ev.clientX - r.left) / c), y = Math.floor((ev.clientY - r.top) / c);
  if (x < 0 || y < 0 || x >= area.shape[1] || y >= area.shape[0]) return null;
  return [x, y];
}

function attachMouse(area, canvas) {
  let down = null;
  canvas.onmousemove = (ev) => {
    const n = nodeAt(area, canvas, ev);
    const tip = $("tip");
    const vals = panels[area.name].lastValues;
    if (!n || !vals) { tip.style.display = "none"; return; }
    const v = vals.values[n[1] * area.shape[1] + n[0]];
    tip.textContent = `${area.name} (${n[0]}, ${n[1]}) ${vals.stage} = ${v === null ? "NaN" : v.toPrecision(4)}`;
    tip.style.left = ev.clientX + 12 + "px";
    tip.style.top = ev.clientY + 12 + "px";
    tip.style.display = "block";
  };
  canvas.onmouseleave = () => { $("tip").style.display = "none"; };
  canvas.onmousedown = (ev) => { down = nodeAt(area, canvas, ev); ev.preventDefault(); };
  canvas.onmouseup = (ev) => {
    const up = nodeAt(area, canvas, ev) || down;
    if (!down || !up) return;
    if ($("clamp-tool").checked) {
      const value = parseFloat($("clamp-value").value);
      control({ action: "clamp", area: area.name, rect: [down[0], down[1], up[0], up[1]], value },
        (r) => `clamped ${r.clamped} node(s) of ${area.name} to ${value}`);
    } else {
      watch(area.name, up[0], up[1]);
    }
    down = null;
  };
}

// Grey as in the thesis: white low, black high.
function drawArea(name, a) {
  const p = panels[name];
  p.lastValues = a;
  if (nsp.view[name].hidden) return;
  const [h, w] = a.shape;
  const ctx = p.canvas.getContext("2d");
  let lo = Infinity, hi = -Infinity;
  for (const v of a.values) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (a.stage === "output") { lo = Math.min(lo, 0); hi = Math.max(hi, 1); }
  if (!(hi > lo)) { hi = lo + 1; }
  const c = cellSize(p.area);
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, p.canvas.width, p.canvas.height);
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
    const v = a.values[y * w + x];
    if (v === null) { ctx.fillStyle = "#f0f"; }
    else { const g = Math.round(255 * (1 - (v - lo) / (hi - lo))); ctx.fillStyle = `rgb(${g},${g},${g})`; }
    ctx.fillRect(x * c, y * c, c - (c > 3 ? 1 : 0), c - (c > 3 ? 1 : 0));
  }
  p.range.textContent = `${a.stage}: ${lo.toPrecision(3)} .. ${hi.toPrecision(3)}`;
}

// ---- world ----------------------------------------------------------------
function drawWorld(wd) {
  const cv = $("world"), ctx = cv.getContext("2d");
  ctx.fillStyle = "#fafafa";
  ctx.fillRect(0, 0, cv.width, cv.height);
  const [x0, y0, x1, y1] = wd.bounds;
  const s = Math.min(cv.width / (x1 - x0), cv.height / (y1 - y0));
  const X = (x) => (x - x0) * s, Y = (y) => cv.height - (y - y0) * s;
  if (wd.view) {
    const [[vx, vy], [vw, vh]] = wd.view;
    ctx.strokeStyle = "#2a9d8f";
    ctx.strokeRect(X(vx), Y(vy + vh), vw * s, vh * s);
  }
  ctx.fillStyle = "#e76f51";
  for (const o of wd.objects) {
    ctx.beginPath();
    if (o.shape === "disc") ctx.arc(X(o.center[0]), Y(o.center[1]), o.radius * s, 0, 2 * Math.PI);
    else ctx.rect(X(o.center[0] - o.size[0] / 2), Y(o.center[1] + o.size[1] / 2), o.size[0] * s, o.size[1] * s);
    ctx.fill();
  }
  ctx.strokeStyle = "#264653";
  ctx.lineCap = "round";
  ctx.lineWidth = Math.max(2, wd.arm_width * s);
  for (const [a, b] of wd.arm) {
    ctx.beginPath(); ctx.moveTo(X(a[0]), Y(a[1])); ctx.lineTo(X(b[0]), Y(b[1])); ctx.stroke();
  }
}

// ---- node history ---------------------------------------------------------
let watched = null;
async function watch(area, x, y) {
  watched = { area, x, y };
  $("history-title").textContent = `${area} (${x}, ${y}), last cycles`;
  await refreshHistory();
}

async function refreshHistory() {
  if (!watched) return;
  try {
    const h = await api(`/api/history?area=${encodeURIComponent(watched.area)}&x=${watched.x}&y=${watched.y}`);
    nsp.history = h;
    plotSeries($("history"), h.cycles, h.stages, $("history-legend"));
  } catch (e) { say("history: " + e.message, true); }
}

function plotSeries(cv, xs, series, legend) {
  const ctx = cv.getContext("2d");
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, cv.width, cv.height);
  let lo = Infinity, hi = -Infinity;
  for (const k in series) for (const v of series[k]) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!xs.length || !(hi >= lo)) return;
  if (hi === lo) hi = lo + 1;
  const x0 = xs[0], x1 = Math.max(xs[xs.length - 1], x0 + 1);
  const X = (x) => 30 + (x - x0) / (x1 - x0) * (cv.width - 36), Y = (v) => cv.height - 16 - (v - lo) / (hi - lo) * (cv.height - 24);
  ctx.fillStyle = "#555"; ctx.font = "10px sans-serif";
  ctx.fillText(hi.toPrecision(3), 0, 10); ctx.fillText(lo.toPrecision(3), 0, cv.height - 16);
  ctx.fillText(x0, 30, cv.height - 3); ctx.fillText(x1, cv.width - 30, cv.height - 3);
  if (legend) legend.innerHTML = "";
  for (const k in series) {
    ctx.strokeStyle = STAGE_COLORS[k] || "#888";
    ctx.beginPath();
    series[k].forEach((v, i) => { if (v !== null) (i ? ctx.lineTo : ctx.moveTo).call(ctx, X(xs[i]), Y(v)); });
    ctx.stroke();
    if (legend) {
      const s = document.createElement("span");
      s.style.color = STAGE_COLORS[k] || "#888";
      s.textContent = k;
      legend.append(s);
    }
  }
}

// ---- state, frames, controls ---------------------------------------------
function sendView() {
  if (nsp.client === null) return;
  const areas = {};
  for (const [name, v] of Object.entries(nsp.view)) if (!v.hidden) areas[name] = v.stage;
  api("/api/view", { client: nsp.client, areas }).catch((e) => say("view: " + e.message, true));
}

function showState(s) {
  nsp.state = s;
  $("cycle").textContent = s.cycle;
  $("cps").textContent = Math.round(s.cycles_per_second);
  $("running").textContent = s.running ? "running" : "paused";
  $("model").textContent = `${s.model} (seed ${s.seed}, ${s.engine})`;
  if (s.error) say("stopped: " + s.error, true);
}

function buildLearning(s) {
  const box = $("learning");
  box.innerHTML = "";
  for (const c of s.classes.filter((c) => c.learns)) {
    const l = document.createElement("label");
    const cb = document.createElement("input");
    cb.type = "checkbox";
    cb.checked = c.learning;
    cb.dataset.class = c.name;
    cb.onchange = () => control({ action: "learning", class: c.name, on: cb.checked });
    l.append(cb, " " + c.name);
    box.append(l, document.createElement("br"));
  }
  if (!box.children.length) box.textContent = "no class learns";
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws${token ? "?token=" + token : ""}`);
  ws.onopen = () => { $("conn").textContent = "live"; };
  ws.onclose = () => { $("conn").textContent = "disconnected, retrying"; nsp.client = null; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "hello") { nsp.client = m.client; sendView(); return; }
    if (m.type !== "frame") return;
    nsp.frames++;
    nsp.last = m;
    $("cycle").textContent = m.cycle;
    $("cps").textContent = Math.round(m.cycles_per_second);
    $("running").textContent = m.running ? "running" : "paused";
    for (const [name, a] of Object.entries(m.areas)) if (panels[name]) drawArea(name, a);
    drawWorld(m.world);
  };
}

async function init() {
  const s = await api("/api/state");
  showState(s);
  $("seed").value = s.seed + 1;
  for (const a of s.areas) makePanel(a, s.stages);
  buildLearning(s);
  $("pause").onclick = () => control({ action: "pause" });
  $("resume").onclick = () => control({ action: "resume" });
  $("step").onclick = () => control({ action: "step", cycles: parseInt($("step-n").value, 10) });
  $("restart").onclick = async () => {
    const seed = parseInt($("seed").value, 10);
    await control({ action: "restart", seed }, () => `restarted with seed ${seed}`);
    $("seed").value = seed + 1;
    buildLearning(await api("/api/state"));
  };
  $("checkpoint").onclick = () => control({ action: "checkpoint" }, (r) => "checkpoint: " + r.path);
  $("export").onclick = async () => {
    const r = await control({ action: "export" }, () => "model exported");
    if (!r) return;
    const a = document.createElement("a");
    a.href = URL.createObjectURL(new Blob([JSON.stringify(r.model, null, 2)], { type: "application/json" }));
    a.download = "model.json";
    a.click();
  };
  $("set").onclick = () => {
    const path = $("set-path").value.trim(), text = $("set-value").value.trim();
    let value;
    try { value = JSON.parse(text); } catch { value = text; }
    control({ action: "set", path, value }, (r) => `${r.path} = ${JSON.stringify(r.value)}`);
  };
  connect();
  setInterval(async () => {
    try { showState(await api("/api/state")); } catch (e) { $("conn").textContent = "server gone"; }
    refreshHistory();
  }, 500);
}

init().catch((e) => say("cannot start: " + e.message, true));
