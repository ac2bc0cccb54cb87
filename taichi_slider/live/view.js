// The live view itself, shared by the browser page (page.js: a websocket) and the
// notebook widget (widget.js: the kernel's comm): the picture, the controls, the
// numbers and the Cs(T) curve, built inside one root element.  Messages in are the
// ones of taichi_slider/live/session.py; commands go out through send(command).
// Binary frame: five little-endian uint32 (kind 0 whole / 1 columns, first column,
// width, height, oldest column of the 1D ring), then width*height*3 RGB bytes.
"use strict";

const LIVE_STYLE = `
  .ts-live { font: 14px system-ui, sans-serif; color: #222; }
  .ts-live h1 { font-size: 16px; font-weight: 600; margin: 0 0 8px; }
  .ts-live .ts-main { display: flex; flex-wrap: wrap; gap: 16px; align-items: flex-start; }
  .ts-live .ts-picture { image-rendering: pixelated; image-rendering: crisp-edges;
             background: #888; max-width: 100%; }
  .ts-live .ts-side { min-width: 300px; }
  .ts-live button, .ts-live select { margin: 2px 2px 2px 0; }
  .ts-live label { display: block; margin-top: 6px; }
  .ts-live input[type=range] { width: 200px; vertical-align: middle; }
  .ts-live table { border-collapse: collapse; margin-top: 8px; }
  .ts-live td { padding: 1px 8px 1px 0; font-variant-numeric: tabular-nums; }
  .ts-live td:first-child { color: #555; }
  .ts-live .ts-curve { border: 1px solid #ccc; margin-top: 8px; }
  .ts-live .ts-message { min-height: 1.4em; margin-top: 6px; color: #064; }
  .ts-live .ts-message.error { color: #a00; }
  .ts-live .ts-connection.closed { color: #a00; }
`;

const LIVE_MARKUP = `
<h1 data-part="title">taichi-slider live</h1>
<div class="ts-main">
  <canvas data-part="picture" class="ts-picture" width="1" height="1"></canvas>
  <div class="ts-side">
    <div>
      <button data-part="pause">pause</button>
      <button data-part="step">step</button>
      <button data-part="reset">reset (new seed)</button>
      <button data-part="save">save frame</button>
      <label>mu <input data-part="mu" type="range" min="0.1" max="32" step="0.1"
        value="2.5"> <span data-part="mu-value"></span></label>
      <label>steps / frame <input data-part="speed" type="range" min="1" max="500"
        step="1" value="20"> <span data-part="speed-value"></span></label>
      <label>colour <select data-part="mode">
        <option value="state">state</option>
        <option value="velocity">velocity</option>
        <option value="energy">energy</option>
      </select></label>
    </div>
    <div data-part="message" class="ts-message"></div>
    <table>
      <tr><td>T</td><td data-part="time"></td></tr>
      <tr><td>steps</td><td data-part="steps"></td></tr>
      <tr><td>stuck fraction Cs</td><td data-part="stuck"></td></tr>
      <tr><td>energy change |E−E₀−W+D|/E₀</td><td data-part="energy"></td></tr>
      <tr><td>steps / s</td><td data-part="rate"></td></tr>
      <tr><td>block-updates / s</td><td data-part="updates"></td></tr>
      <tr><td>frames / s received</td><td data-part="fps"></td></tr>
      <tr><td data-part="viewers-label">pages watching</td><td data-part="viewers"></td></tr>
      <tr><td>connection</td><td data-part="connection" class="ts-connection">connecting</td></tr>
    </table>
    <canvas data-part="curve" class="ts-curve" width="360" height="200"></canvas>
  </div>
</div>`;

function liveFormat(value, digits) {
  if (value === null || value === undefined) return "–";
  if (Math.abs(value) >= 1e5) return value.toExponential(digits);
  if (Math.abs(value) >= 1e3) return value.toFixed(0);
  if (value !== 0 && Math.abs(value) < 1e-3) return value.toExponential(digits);
  return value.toFixed(digits);
}

// Build the view inside `root`; `send(command)` carries a command away.  With
// `ids`, every part also gets its name as id (the page's own document: one view).
// Returns the view's state (frames, status, errors, replies, history, ...) with its
// entry points: frame(ArrayBuffer or DataView), message(object), connection(text).
function liveView(root, send, ids) {
  root.classList.add("ts-live");
  const style = document.createElement("style");
  style.textContent = LIVE_STYLE;
  root.appendChild(style);
  const body = document.createElement("div");
  body.innerHTML = LIVE_MARKUP;
  root.appendChild(body);
  const parts = {};
  for (const element of body.querySelectorAll("[data-part]")) {
    parts[element.dataset.part] = element;
    if (ids) element.id = element.dataset.part;
  }
  const $ = (name) => parts[name];
  const live = {
    frames: 0, dim: 2, status: null, errors: [], replies: [], history: [], run: 0,
    scale: 8, columns: 800, times: [], send, parts,
  };
  const picture = $("picture");
  const ring = document.createElement("canvas");  // 1D: the ring of columns
  const dragging = {};
  let start = 0;

  function say(text, error) {
    $("message").textContent = text;
    $("message").className = error ? "ts-message error" : "ts-message";
  }

  function fitSize(canvas, width, height) {
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
  }

  function toImage(ctx, bytes, width, height) {
    const image = ctx.createImageData(width, height);
    const out = image.data;
    for (let i = 0, j = 0; i < width * height; i++, j += 3) {
      out[4 * i] = bytes[j];
      out[4 * i + 1] = bytes[j + 1];
      out[4 * i + 2] = bytes[j + 2];
      out[4 * i + 3] = 255;
    }
    return image;
  }

  function drawRing() {
    const w = ring.width, h = ring.height;
    fitSize(picture, w, h);
    const ctx = picture.getContext("2d");
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(ring, start, 0, w - start, h, 0, 0, w - start, h);
    if (start > 0) ctx.drawImage(ring, 0, 0, start, h, w - start, 0, start, h);
    const rows = Math.max(live.scale, Math.floor(400 / Math.max(1, h)), 1);
    picture.style.width = `${w}px`;
    picture.style.height = `${h * rows}px`;
  }

  live.frame = function (data) {
    const view = data instanceof DataView ? data : new DataView(data);
    const [kind, x, width, height, oldest] = [0, 4, 8, 12, 16].map(
      (k) => view.getUint32(k, true));
    const bytes = new Uint8Array(view.buffer, view.byteOffset + 20, width * height * 3);
    if (live.dim === 2) {
      fitSize(picture, width, height);
      const ctx = picture.getContext("2d");
      ctx.putImageData(toImage(ctx, bytes, width, height), 0, 0);
      picture.style.width = `${width * live.scale}px`;
    } else {
      if (kind === 0) fitSize(ring, width, height);
      const rctx = ring.getContext("2d");
      rctx.putImageData(toImage(rctx, bytes, width, height), x, 0);
      start = oldest;
      drawRing();
    }
    live.frames += 1;
    const now = performance.now();
    live.times.push(now);
    while (live.times.length && live.times[0] < now - 1000) live.times.shift();
  };

  function drawCurve() {
    const canvas = $("curve");
    const ctx = canvas.getContext("2d");
    const w = canvas.width, h = canvas.height, left = 36, bottom = 22, top = 16;
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#222";
    ctx.font = "11px system-ui, sans-serif";
    const points = live.history;
    const tMax = Math.max(points.length ? points[points.length - 1][0] : 0, 1e-9);
    const X = (t) => left + (w - left - 8) * t / tMax;
    const Y = (c) => top + (h - top - bottom) * (1 - c);
    ctx.strokeStyle = "#999";
    ctx.strokeRect(left, top, w - left - 8, h - top - bottom);
    ctx.fillText("Cs(T)", 4, 11);
    ctx.fillText("1", left - 12, Y(1) + 4);
    ctx.fillText("0", left - 12, Y(0) + 4);
    ctx.fillText("0", left, h - 6);
    ctx.fillText(`T = ${liveFormat(tMax, 1)}`, w - 80, h - 6);
    ctx.strokeStyle = "#c33";
    ctx.beginPath();
    points.forEach(([t, c], i) => (i ? ctx.lineTo(X(t), Y(c)) : ctx.moveTo(X(t), Y(c))));
    ctx.stroke();
  }

  function onStatus(s) {
    live.status = s;
    const fmt = liveFormat;
    $("title").textContent = s.scene;
    $("time").textContent = fmt(s.time, 2);
    $("steps").textContent = s.steps;
    $("stuck").textContent = fmt(s.stuck_fraction, 4);
    const change = s.energy_change;
    $("energy").textContent = change === null ? "–" : change.toExponential(2);
    $("rate").textContent = fmt(s.steps_per_s, 0);
    $("updates").textContent = fmt(s.block_updates_per_s, 2);
    $("fps").textContent = String(live.times.length);
    $("viewers").textContent = s.viewers;
    $("pause").textContent = s.paused ? "resume" : "pause";
    for (const [id, value] of [["mu", s.mu], ["speed", s.speed]]) {
      if (!dragging[id]) $(id).value = value;
    }
    $("mu-value").textContent = String(s.mu);
    $("speed-value").textContent = String(s.speed);
    $("mode").value = s.mode;
    if (s.run !== live.run) {
      live.run = s.run;
      live.history = [];
    }
    const last = live.history[live.history.length - 1];
    if (s.point && (!last || s.point[0] > last[0])) live.history.push(s.point);
    if (live.history.length > 4000) {
      live.history = live.history.filter((_, i) => i % 2 === 0);
    }
    drawCurve();
  }

  live.message = function (message) {
    if (message.type === "status") onStatus(message);
    else if (message.type === "hello") {
      live.dim = message.dim;
      live.scale = message.scale;
      live.columns = message.controls.columns;
      live.history = message.history.slice();
      live.run = message.run;  // the curve so far is this run's: kept by its status
    } else if (message.type === "error") {
      live.errors.push(message.message);
      say(message.message, true);
    } else {
      live.replies.push(message);
      if (message.type === "saved") say(`saved ${message.path}`, false);
    }
  };

  live.connection = function (text, closed) {
    $("connection").textContent = text;
    $("connection").className = closed ? "ts-connection closed" : "ts-connection";
  };

  for (const id of ["mu", "speed"]) {
    const input = $(id);
    input.addEventListener("input", () => {
      dragging[id] = true;
      $(`${id}-value`).textContent = input.value;
    });
    input.addEventListener("change", () => {
      dragging[id] = false;
      const value = id === "mu" ? parseFloat(input.value) : parseInt(input.value, 10);
      send({ type: id, value });
    });
  }
  $("pause").addEventListener("click", () => {
    send({ type: live.status && live.status.paused ? "resume" : "pause" });
  });
  $("step").addEventListener("click", () => send({ type: "step" }));
  $("reset").addEventListener("click", () => send({ type: "reset" }));
  $("save").addEventListener("click", () => send({ type: "save" }));
  $("mode").addEventListener("change", () => send({ type: "mode", value: $("mode").value }));
  return live;
}
