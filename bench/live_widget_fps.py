"""Frames per second that the notebook view (``ts.view``) delivers from a kernel.

A real IPython kernel (jupyter_client) runs ``ts.view`` on the 2D 64 x 64 periodic
scene, mu = 2.5, 20 steps per frame; this process plays the notebook's frontend: it
opens one view over the widget's comm (as the widget's script does) and counts the
frames (comm messages carrying a binary buffer of 64 x 64 RGB at block resolution)
that reach it for ``--seconds`` after a warm-up.  The simulation's own rate comes
from the widget's status.  The kernel stays free meanwhile: the time a cell
``1 + 1`` takes to answer is printed too.

    python bench/live_widget_fps.py [--seconds 8] [--max-fps 30]
"""

import argparse
import os
import sys
import time

from common import machine
from jupyter_client.manager import start_new_kernel


def execute(kc, code: str) -> list[str]:
    """Run ``code`` in the kernel; its results' text."""
    msg_id = kc.execute(code)
    out = []
    while True:
        m = kc.get_iopub_msg(timeout=120)
        if m["parent_header"].get("msg_id") != msg_id:
            continue
        if m["msg_type"] == "error":
            raise RuntimeError("\n".join(m["content"]["traceback"]))
        if m["msg_type"] == "execute_result":
            out.append(m["content"]["data"]["text/plain"])
        if m["msg_type"] == "status" and m["content"]["execution_state"] == "idle":
            return out


def count(kc, comm_id: str, seconds: float) -> tuple[int, int, dict]:
    """Frames and their bytes received over ``seconds``, and the last status."""
    frames, nbytes, status = 0, 0, {}
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        try:
            m = kc.get_iopub_msg(timeout=left)
        except Exception:
            break
        content = m["content"]
        if m["msg_type"] != "comm_msg" or content.get("comm_id") != comm_id:
            continue
        data = content.get("data", {})
        if data.get("method") == "custom" and m.get("buffers"):
            frames += 1
            nbytes += len(m["buffers"][0])
        elif data.get("method") == "update" and "status" in data.get("state", {}):
            status = data["state"]["status"]
    return frames, nbytes, status


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--warmup", type=float, default=2.0)
    parser.add_argument("--max-fps", type=float, default=30.0)
    parser.add_argument("--steps-per-frame", type=int, default=20)
    args = parser.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    km, kc = start_new_kernel(kernel_name="python3", env=env)
    try:
        (comm_id,) = execute(
            kc,
            "import taichi_slider as ts\nts.init('cpu')\n"
            "w = ts.view(ts.Scene(dim=2, size=64, mu=2.5, t_end=6000, seed=0), "
            f"steps_per_frame={args.steps_per_frame}, max_fps={args.max_fps})\n"
            "w.comm.comm_id",
        )
        comm_id = comm_id.strip("'")
        opening = {"method": "custom", "content": {"type": "open", "view": "bench"}}
        message = kc.session.msg("comm_msg", {"comm_id": comm_id, "data": opening})
        kc.session.send(kc.shell_channel.socket, message)
        count(kc, comm_id, args.warmup)
        frames, nbytes, status = count(kc, comm_id, args.seconds)
        started = time.monotonic()
        execute(kc, "1 + 1")
        answer = time.monotonic() - started
    finally:
        km.shutdown_kernel(now=True)
    print(f"machine: {machine()}")
    print("2D 64x64 periodic, mu = 2.5, verlet, 8 px per block (scaled in the view)")
    print(
        f"cap {args.max_fps:g}/s: {frames / args.seconds:.1f} frames/s delivered, "
        f"{nbytes / max(frames, 1):.0f} bytes each; simulation "
        f"{status.get('block_updates_per_s', 0):.3g} block-updates/s "
        f"({status.get('steps_per_s', 0):.0f} steps/s); a cell answered in "
        f"{answer * 1000:.0f} ms meanwhile"
    )


if __name__ == "__main__":
    main()
