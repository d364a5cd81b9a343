// polyshade explore: builds its controls from /api/params, asks /api/frame for each change.
// At most one request is in flight; changes made meanwhile replace each other (only the latest is
// sent when the current one returns), and the server drops requests of this session that a newer
// one overtook (HTTP 409), so the panes never lag behind a slider.
"use strict";

const SESSION = Math.random().toString(36).slice(2, 12);
const state = {};          // parameter name -> value as sent (text)
const controls = {};       // parameter name -> {input, output, row}
let schema = [];
let meshInfo = {};
let inflight = false;
let pending = null;        // the latest query not yet sent
let lastQuery = null;      // the query of the frame on screen (or in flight)
let frames = 0;
let lastFrame = null;

const $ = (id) => document.getElementById(id);

function fmt(value, digits) {
  if (value === null || value === undefined) return "–";
  if (value === "inf") return "∞";
  return Number(value).toFixed(digits);
}

function linearToHex(text) {
  // "0.9,0.5,0.2" (linear RGB in [0, 1]) or "#rrggbb" -> "#rrggbb" for <input type=color>.
  if (text.startsWith("#")) return text;
  return "#" + text.split(",").map((x) => Math.round(Math.min(1, Math.max(0, +x)) * 255)
    .toString(16).padStart(2, "0")).join("");
}

function showValue(p) {
  const c = controls[p.name];
  if (!c || !c.output) return;
  let v = state[p.name];
  if (p.name === "row" && v === "middle") v = "mid";
  else if (p.kind === "float") v = (+v).toFixed(p.step === "any" ? 1 : Math.max(0, -Math.floor(Math.log10(p.step || 1))));
  c.output.textContent = v;
}

function makeControl(p, fieldset) {
  const row = document.createElement("div");
  row.className = "ctl";
  const label = document.createElement("label");
  label.textContent = p.label;
  label.title = p.help || p.label;
  label.htmlFor = "p-" + p.name;
  row.appendChild(label);
  let input;
  let output = null;
  if (p.kind === "choice") {
    input = document.createElement("select");
    for (const choice of p.choices) {
      const o = document.createElement("option");
      o.value = o.textContent = choice;
      input.appendChild(o);
    }
    input.value = p.default;
  } else if (p.kind === "color") {
    input = document.createElement("input");
    input.type = "color";
    input.value = linearToHex(String(p.default));
  } else if (p.name === "width" || p.name === "height") {
    input = document.createElement("input");
    input.type = "number";
    input.min = p.low; input.max = p.high; input.step = 16;
    input.value = p.default;
  } else {
    input = document.createElement("input");
    input.type = "range";
    input.min = p.low; input.max = p.high; input.step = p.step || "any";
    input.value = p.name === "row" ? 0 : (p.kind === "crease" ? 30 : p.default);
  }
  input.id = "p-" + p.name;
  input.dataset.param = p.name;
  input.title = p.help || p.label;
  row.appendChild(input);
  if (input.type === "range") {
    output = document.createElement("output");
    row.appendChild(output);
  } else {
    row.appendChild(document.createElement("span"));
  }
  if (p.kind === "crease") {
    // "off" unless the box is ticked.
    const box = document.createElement("input");
    box.type = "checkbox";
    box.id = "p-crease-on";
    box.title = "use a crease angle";
    label.textContent = "";
    label.appendChild(box);
    label.appendChild(document.createTextNode(" " + p.label));
    box.addEventListener("change", () => { state.crease = box.checked ? input.value : "off"; input.disabled = !box.checked; showValue(p); changed(); });
    input.disabled = true;
  }
  state[p.name] = String(p.default);
  const event = input.type === "number" || input.tagName === "SELECT" || input.type === "color" ? "change" : "input";
  input.addEventListener(event, () => {
    let v = input.value;
    if (input.type === "color") v = input.value;
    if (p.kind === "crease" && !$("p-crease-on").checked) v = "off";
    if (input.type === "number") {
      const n = Math.round(+v);
      if (!Number.isFinite(n) || n < p.low || n > p.high) { setStatus(`${p.name} must be between ${p.low} and ${p.high}`, true); return; }
      v = String(n);
    }
    state[p.name] = v;
    showValue(p);
    if (p.name === "height") clampRow();
    if (p.name === "light_type") updateEnabled();
    if (p.name === "azimuth" || p.name === "elevation") drawLightBall();
    changed();
  });
  // Also react to "input" on colour pickers so a drag in the picker follows live.
  if (input.type === "color") input.addEventListener("input", () => { state[p.name] = input.value; changed(); });
  fieldset.appendChild(row);
  controls[p.name] = { input, output, row };
  showValue(p);
}

function clampRow() {
  const c = controls.row;
  const h = +state.height;
  c.input.max = h - 1;
  if (state.row !== "middle" && +state.row > h - 1) state.row = String(h - 1);
  c.input.value = state.row === "middle" ? Math.floor(h / 2) : state.row;
  showValue(schema.find((p) => p.name === "row"));
}

function setRow(row) {
  state.row = String(row);
  controls.row.input.value = row;
  showValue(schema.find((p) => p.name === "row"));
  changed();
}

function updateEnabled() {
  controls.distance.row.classList.toggle("disabled", state.light_type !== "point");
  controls.distance.input.disabled = state.light_type !== "point";
  controls.level.row.classList.toggle("hidden", !meshInfo.builtin);
}

function query() {
  const parts = [];
  for (const p of schema) {
    if (p.name === "session") continue;
    if (String(state[p.name]) === String(p.default)) continue;  // defaults stay implicit
    parts.push(encodeURIComponent(p.name) + "=" + encodeURIComponent(state[p.name]));
  }
  return parts.join("&");
}

function changed() {
  const q = query();
  if (q === lastQuery && !inflight) return;
  if (inflight) { pending = q; return; }
  send(q);
}

function setStatus(text, isError) {
  const s = $("status");
  s.textContent = text;
  s.classList.toggle("error", !!isError);
}

async function send(q) {
  inflight = true;
  lastQuery = q;
  const started = performance.now();
  try {
    const response = await fetch("/api/frame?" + (q ? q + "&" : "") + "session=" + SESSION, { cache: "no-store" });
    const data = await response.json();
    if (response.status === 409) {
      // overtaken by a newer request of this page: nothing to show
    } else if (!response.ok) {
      setStatus(data.error || `HTTP ${response.status}`, true);
    } else {
      show(data, performance.now() - started);
    }
  } catch (error) {
    setStatus("no answer from the server: " + error, true);
  } finally {
    inflight = false;
    if (pending !== null) {
      const next = pending;
      pending = null;
      if (next !== lastQuery) send(next);
    }
  }
}

function figures(e) {
  return `MAE <b>${fmt(e.mae, 3)}</b> · max <b>${fmt(e.max_abs, 0)}</b> · PSNR <b>${fmt(e.psnr, 2)}</b> dB` +
    `<br>covered in both ${e.covered_both} · only here ${e.only_image} · only in reference ${e.only_reference}`;
}

function show(data, roundTrip) {
  lastFrame = data;
  for (const pane of data.panes) {
    $("img-" + pane.side).src = pane.image;
    $("cap-" + pane.side).innerHTML =
      `<b>${pane.side}: ${pane.mode}</b> · render <b>${fmt(pane.ms, 1)} ms</b> · ${pane.triangles_drawn} triangles drawn<br>` +
      `vs ${data.error.reference}: ` + figures(pane.error);
  }
  const of = data.panes.find((p) => p.side === data.error.of);
  $("img-error").src = data.error.image;
  $("cap-error-text").innerHTML =
    `<b>|${of.side} (${of.mode}) − ${data.error.reference}|</b>, max over R, G, B; white = ${fmt(data.error.scale, 0)} units` +
    `<br><span class="magenta">■</span> covered in one image only · reference ${fmt(data.error.ms, 1)} ms`;
  drawLegend(data.error);
  for (const mark of document.querySelectorAll(".rowmark")) {
    mark.style.top = ((data.profile.row + 0.5) / +state.height * 100) + "%";
  }
  $("row-label").textContent = `(row ${data.profile.row}, from ${data.profile.source === "separate render" ? "a separate Gouraud render" : "the " + data.profile.source + " pane"})`;
  drawPlot(data.profile);
  const t = data.timing_ms;
  frames += 1;
  document.body.dataset.frames = String(frames);
  setStatus(`${state.width}×${state.height} · server ${fmt(t.total, 0)} ms (renders ${data.panes.map((p) => fmt(p.ms, 1)).join(" + ")}, ` +
    `reference ${fmt(t.reference, 1)}, PNG ${fmt(t.encode, 1)}) · round trip ${fmt(roundTrip, 0)} ms · ${data.mesh.triangles} triangles`);
}

function drawLegend(err) {
  const c = $("legend");
  const g = c.getContext("2d");
  const grad = g.createLinearGradient(0, 0, c.width, 0);
  err.ramp.forEach((rgb, i) => grad.addColorStop(i / (err.ramp.length - 1), `rgb(${rgb.join(",")})`));
  g.fillStyle = grad;
  g.fillRect(0, 0, c.width, c.height);
}

// ---- the light direction: a small sphere to drag on ------------------------------------------
function lightVector() {
  const az = (+state.azimuth) * Math.PI / 180, el = (+state.elevation) * Math.PI / 180;
  return [Math.cos(el) * Math.sin(az), Math.sin(el), Math.cos(el) * Math.cos(az)];
}

function drawLightBall() {
  const c = $("light-ball");
  if (!c) return;
  const g = c.getContext("2d");
  const r = c.width / 2 - 4, cx = c.width / 2, cy = c.height / 2;
  const [lx, ly, lz] = lightVector();
  g.clearRect(0, 0, c.width, c.height);
  const grad = g.createRadialGradient(cx + lx * r * 0.6, cy - ly * r * 0.6, 1, cx, cy, r * 1.4);
  grad.addColorStop(0, lz >= 0 ? "#ddd" : "#666");
  grad.addColorStop(1, "#111");
  g.fillStyle = grad;
  g.beginPath(); g.arc(cx, cy, r, 0, 2 * Math.PI); g.fill();
  g.strokeStyle = "#555"; g.stroke();
  g.beginPath();
  g.arc(cx + lx * r, cy - ly * r, 5, 0, 2 * Math.PI);
  g.strokeStyle = "#e6801a"; g.lineWidth = 2;
  if (lz >= 0) { g.fillStyle = "#e6801a"; g.fill(); }
  g.stroke(); g.lineWidth = 1;
}

function setupLightBall(fieldset) {
  const c = document.createElement("canvas");
  c.id = "light-ball";
  c.width = c.height = 110;
  c.title = "drag to move the light (front hemisphere; shift: back)";
  fieldset.appendChild(c);
  let dragging = false;
  const move = (ev) => {
    const rect = c.getBoundingClientRect();
    const r = rect.width / 2 - 4 * rect.width / c.width;
    let x = (ev.clientX - rect.left - rect.width / 2) / r;
    let y = -(ev.clientY - rect.top - rect.height / 2) / r;
    const len = Math.hypot(x, y);
    if (len > 1) { x /= len; y /= len; }
    let z = Math.sqrt(Math.max(0, 1 - x * x - y * y));
    if (ev.shiftKey) z = -z;
    const az = Math.atan2(x, z) * 180 / Math.PI, el = Math.asin(Math.max(-1, Math.min(1, y))) * 180 / Math.PI;
    for (const [name, v] of [["azimuth", az], ["elevation", el]]) {
      state[name] = v.toFixed(2);
      controls[name].input.value = state[name];
      showValue(schema.find((p) => p.name === name));
    }
    drawLightBall();
    changed();
  };
  c.addEventListener("pointerdown", (ev) => { dragging = true; c.setPointerCapture(ev.pointerId); move(ev); });
  c.addEventListener("pointermove", (ev) => { if (dragging) move(ev); });
  c.addEventListener("pointerup", () => { dragging = false; });
  drawLightBall();
}

// ---- Mach bands: flat steps ------------------------------------------------------------------
function drawSteps() {
  const n = +$("steps").value, contrast = +$("contrast").value;
  $("steps-out").textContent = n;
  $("contrast-out").textContent = contrast.toFixed(2);
  const c = $("steps-canvas");
  const g = c.getContext("2d");
  const top = 140, w = c.width;
  g.fillStyle = "#000";
  g.fillRect(0, 0, w, c.height);
  const levels = [];
  for (let i = 0; i < n; i++) {
    const v = n === 1 ? 0.5 : 0.5 - contrast / 2 + contrast * i / (n - 1);
    levels.push(v);
    const byte = Math.round(v * 255);
    g.fillStyle = `rgb(${byte},${byte},${byte})`;
    const x0 = Math.round(i * w / n), x1 = Math.round((i + 1) * w / n);
    g.fillRect(x0, 0, x1 - x0, top);
  }
  // The intensity along any row: a staircase, flat on every step.
  g.strokeStyle = "#e6801a";
  g.beginPath();
  const y = (v) => c.height - 6 - v * (c.height - top - 12);
  for (let i = 0; i < n; i++) {
    const x0 = i * w / n, x1 = (i + 1) * w / n;
    if (i === 0) g.moveTo(x0, y(levels[i])); else g.lineTo(x0, y(levels[i]));
    g.lineTo(x1, y(levels[i]));
  }
  g.stroke();
}

// ---- the Gouraud scanline plot ---------------------------------------------------------------
function drawSeries(g, values, x, y, color, dashed) {
  g.strokeStyle = color;
  g.setLineDash(dashed ? [4, 3] : []);
  g.beginPath();
  let drawing = false;
  values.forEach((v, i) => {
    if (v === null) { drawing = false; return; }
    if (drawing) g.lineTo(x(i), y(v)); else { g.moveTo(x(i), y(v)); drawing = true; }
  });
  g.stroke();
  g.setLineDash([]);
}

function drawPlot(profile) {
  const c = $("plot");
  const g = c.getContext("2d");
  const W = c.width, H = c.height, pad = 34, mid = Math.round(H * 0.55);
  g.fillStyle = "#0c0d10";
  g.fillRect(0, 0, W, H);
  const n = profile.width;
  const x = (i) => pad + (i + 0.5) / n * (W - pad - 6);
  const colors = { r: "#ff5555", g: "#55dd55", b: "#6699ff" };
  const faint = { r: "#aa7777", g: "#77aa77", b: "#7788bb" };
  // intensity, 0..255
  const yI = (v) => mid - 8 - v / 255 * (mid - 16);
  g.fillStyle = "#9aa0aa"; g.font = "10px sans-serif";
  g.fillText("255", 4, yI(255) + 4); g.fillText("0", 4, yI(0) + 4);
  g.fillText("I", 4, (yI(0) + yI(255)) / 2);
  g.strokeStyle = "#333"; g.beginPath(); g.moveTo(pad, yI(0)); g.lineTo(W, yI(0)); g.moveTo(pad, yI(255)); g.lineTo(W, yI(255)); g.stroke();
  for (const ch of ["r", "g", "b"]) {
    drawSeries(g, profile.reference_values[ch], x, yI, faint[ch], true);
    drawSeries(g, profile.gouraud[ch], x, yI, colors[ch], false);
  }
  // derivative, symmetric range
  let m = 0.5;
  // The scale ignores the silhouette (the step from background to surface), which would dwarf the
  // jumps at the triangle edges this plot is for.
  for (const ch of ["r", "g", "b"]) {
    const d = profile.gouraud_derivative[ch];
    for (let i = 1; i + 1 < d.length; i++) if (d[i] !== null && d[i - 1] !== null && d[i + 1] !== null) m = Math.max(m, Math.abs(d[i]));
  }
  const top = mid + 8, bottom = H - 8;
  const yD = (v) => (top + bottom) / 2 - Math.max(-1, Math.min(1, v / m)) * (bottom - top) / 2;
  const xd = (i) => pad + (i + 1) / n * (W - pad - 6);
  g.strokeStyle = "#333"; g.beginPath(); g.moveTo(pad, yD(0)); g.lineTo(W, yD(0)); g.stroke();
  g.fillStyle = "#9aa0aa";
  g.fillText("+" + m.toFixed(1), 2, top + 8); g.fillText("−" + m.toFixed(1), 2, bottom);
  g.fillText("dI/dx", 2, yD(0) + 4);
  for (const ch of ["r", "g", "b"]) {
    drawSeries(g, profile.reference_derivative[ch], xd, yD, faint[ch], true);
    drawSeries(g, profile.gouraud_derivative[ch], xd, yD, colors[ch], false);
  }
}

// ---- start -------------------------------------------------------------------------------
async function start() {
  let data;
  try {
    data = await (await fetch("/api/params", { cache: "no-store" })).json();
  } catch (error) {
    setStatus("cannot reach the server: " + error, true);
    return;
  }
  schema = data.params;
  meshInfo = data.mesh;
  $("mesh-name").textContent = meshInfo.name + (meshInfo.builtin ? "" : ` (${meshInfo.triangles} triangles)`) +
    ` · errors against the ${meshInfo.reference}`;
  const root = $("controls");
  root.textContent = "";
  const groups = {};
  for (const p of schema) {
    if (!p.group) continue;
    if (!groups[p.group]) {
      const fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = p.group;
      fs.appendChild(lg);
      root.appendChild(fs);
      groups[p.group] = fs;
    }
    makeControl(p, groups[p.group]);
    if (p.name === "elevation") setupLightBall(groups[p.group]);
  }
  state.session = "";
  clampRow();
  updateEnabled();
  for (const img of document.querySelectorAll(".imgwrap img")) {
    img.addEventListener("click", (ev) => {
      const rect = img.getBoundingClientRect();
      const row = Math.floor((ev.clientY - rect.top) / rect.height * +state.height);
      setRow(Math.max(0, Math.min(+state.height - 1, row)));
    });
  }
  $("steps").addEventListener("input", drawSteps);
  $("contrast").addEventListener("input", drawSteps);
  drawSteps();
  changed();
}

document.addEventListener("DOMContentLoaded", start);
