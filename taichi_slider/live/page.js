// The live page: frames (block resolution, RGB) and status in, commands out.
// Binary frame: five little-endian uint32 (kind 0 whole / 1 columns, first column,
// width, height, oldest column of the 1D ring), then width*height*3 RGB bytes.
"use strict";

const live = {
  frames: 0, dim: 2, status: null, errors: [], replies: [], history: [], run: 0,
  scale: 8, columns: 800, socket: null, times: [],
};
window.live = live;

const $ = (id) => document.getElementById(id);
const picture = $("picture");
const ring = document.createElement("canvas");  // 1D: the ring of columns
let start = 0;

function send(command) {
  if (live.socket && live.socket.readyState === WebSocket.OPEN) {
    live.socket.send(JSON.stringify(command));
  }
}
live.send = send;

function say(text, error) {
  const box = $("message");
  box.textContent = text;
  box.className = error ? "error" : "";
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

function onFrame(buffer) {
  const head = new DataView(buffer, 0, 20);
  const [kind, x, width, height, oldest] = [0, 4, 8, 12, 16].map(
    (k) => head.getUint32(k, true));
  const bytes = new Uint8Array(buffer, 20);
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

function fmt(value, digits) {
  if (value === null || value === undefined) return "–";
  if (Math.abs(value) >= 1e5) return value.toExponential(digits);
  if (Math.abs(value) >= 1e3) return value.toFixed(0);
  if (value !== 0 && Math.abs(value) < 1e-3) {
    return value.toExponential(digits);
  }
  return value.toFixed(digits);
}

function onStatus(s) {
  live.status = s;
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
  if (live.history.length > 4000) live.history = live.history.filter((_, i) => i % 2 === 0);
  drawCurve();
}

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
  ctx.fillText(`T = ${fmt(tMax, 1)}`, w - 80, h - 6);
  ctx.strokeStyle = "#c33";
  ctx.beginPath();
  points.forEach(([t, c], i) => (i ? ctx.lineTo(X(t), Y(c)) : ctx.moveTo(X(t), Y(c))));
  ctx.stroke();
}

function onText(text) {
  const message = JSON.parse(text);
  if (message.type === "status") onStatus(message);
  else if (message.type === "hello") {
    live.dim = message.dim;
    live.scale = message.scale;
    live.columns = message.controls.columns;
    live.history = message.history.slice();
  } else if (message.type === "error") {
    live.errors.push(message.message);
    say(message.message, true);
  } else {
    live.replies.push(message);
    if (message.type === "saved") say(`saved ${message.path}`, false);
  }
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => { $("connection").textContent = "open"; };
  socket.onmessage = (event) => {
    if (typeof event.data === "string") onText(event.data);
    else onFrame(event.data);
  };
  socket.onclose = () => {
    const box = $("connection");
    box.textContent = "closed: reload the page (or restart the server)";
    box.className = "closed";
  };
  live.socket = socket;
}

const dragging = {};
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
connect();
