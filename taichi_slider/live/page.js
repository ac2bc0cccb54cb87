// The browser page: the live view (view.js) fed by the server's websocket.
"use strict";

const live = liveView(document.getElementById("live"), send, true);
window.live = live;

function send(command) {
  if (live.socket && live.socket.readyState === WebSocket.OPEN) {
    live.socket.send(JSON.stringify(command));
  }
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => live.connection("open", false);
  socket.onmessage = (event) => {
    if (typeof event.data === "string") live.message(JSON.parse(event.data));
    else live.frame(event.data);
  };
  socket.onclose = () => {
    live.connection("closed: reload the page (or restart the server)", true);
  };
  live.socket = socket;
}

connect();
