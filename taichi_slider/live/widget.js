// The notebook widget (anywidget): the live view (view.js, placed before this text
// by taichi_slider/live/widget.py) fed by the kernel's comm.  Each view says it is
// open, then that it is alive every HEARTBEAT ms, and that it is gone when the
// notebook removes it: the kernel runs the simulation only while a view is open.
const HEARTBEAT = 2000;

function render({ model, el }) {
  const id = Math.random().toString(36).slice(2) + Date.now().toString(36);
  const live = liveView(el, (command) => model.send(command), false);
  live.parts["viewers-label"].textContent = "views open";
  live.connection("kernel", false);
  el.live = live;
  const onCustom = (message, buffers) => {
    if (message.type === "frame") live.frame(buffers[0]);
    else live.message(message);
  };
  model.on("msg:custom", onCustom);
  const onStatus = () => live.message(model.get("status"));
  model.on("change:status", onStatus);
  if (model.get("status") && model.get("status").type) onStatus();
  model.send({ type: "open", view: id });
  const timer = setInterval(() => model.send({ type: "alive", view: id }), HEARTBEAT);
  return () => {
    clearInterval(timer);
    model.off("msg:custom", onCustom);
    model.off("change:status", onStatus);
    model.send({ type: "close", view: id });
  };
}

export default { render };
