"""Where the exact solver's time goes: a sampling profile of its compiled 1D loop.

Runs one realization of ``integrator = "exact"`` (1D periodic, mu = 2 by default)
under Linux ``perf`` and prints

* the share of the samples in each function (numba's compiled functions by their
  Python names, library functions by their symbols), and
* who calls the reference counts (``NRT_incref`` / ``NRT_decref``, numba's atomic
  counters of an array's owners): the compiled code has no frame pointers, so each
  such sample's caller is read from the return address on its stack (perf's copy
  of the stack's first bytes).

``--phase transient`` profiles the random start to ``--t`` (default 1000);
``--phase steady`` the span ``--t`` (default 20000: the steady state's events are
rare) from an MD state (verlet, dt = 0.025) at ``--steady-from`` (3000).

``--dim 2`` (2D ``--size`` x ``--size``, default 64) profiles the 2D solver, the
compiled series tier (:mod:`taichi_slider.solvers.exact.series`), the same way
(default spans 100 steady, 20 transient); ``--cprofile`` profiles its Python side
with cProfile instead (the functions by their own time).  ``--chunk C`` advances in
steps of C time units, as a run that records every C does.  Small compiled
functions that LLVM inlines count as their callers' time.

perf names compiled code through a map file, ``/tmp/perf-<pid>.map``, written here
from numba's libraries.  Numba keeps a function's code but not its names when it
loads it from its cache, so this script compiles into a fresh cache directory
(``NUMBA_CACHE_DIR``): it takes a minute or two before the profiled run.

    python bench/exact_profile.py --phase transient
    python bench/exact_profile.py --phase steady --t 20000
    python bench/exact_profile.py --phase transient --json out/exact_profile.json
    python bench/exact_profile.py --dim 2 --phase steady
    python bench/exact_profile.py --dim 2 --phase steady --chunk 1 \
        --state out/steady_2d64.npz --steady-from 6000 --mu 2.5 --t 500

Needs ``perf`` (Debian: ``linux-perf``), allowed to sample this user's processes
(``kernel.perf_event_paranoid`` at most 2).
"""

from __future__ import annotations

import argparse
import bisect
import collections
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

REFCOUNTS = ("NRT_incref", "NRT_decref")


def short_name(symbol: str) -> str:
    """``taichi_slider.solvers.exact.search._search_dense`` -> ``_search_dense``
    (numba's mangled names: ``..5exact6search13_search_denseB4v..``), others
    unchanged."""
    m = re.search(r"5exact(\d+)", symbol)
    if m:
        rest = symbol[m.end() + int(m.group(1)) :]  # past the module's name
        length = re.match(r"\d+", rest)
        if length:
            start = length.end()
            return rest[start : start + int(length.group())]
    m = re.search(r"(\d+)listobject(\d+)", symbol)
    if m:
        return "typed list " + symbol[m.end() : m.end() + int(m.group(2))]
    return symbol


def compiled_functions(modules) -> list[tuple[int, str]]:
    """``(address, symbol)`` of every function numba compiled for the dispatchers
    of ``modules`` (and what they link in), sorted."""
    from numba.core.registry import CPUDispatcher

    found = set()
    for module, name in ((m, name) for m in modules for name in dir(m)):
        dispatcher = getattr(module, name)
        if not isinstance(dispatcher, CPUDispatcher):
            continue
        for cres in dispatcher.overloads.values():
            library = cres.library
            for function in library._final_module.functions:
                if function.is_declaration:
                    continue
                address = library.get_pointer_to_function(function.name)
                if address:
                    found.add((address, function.name))
    return sorted(found)


def function_spans(functions: list[tuple[int, str]]) -> list[tuple[int, int, str]]:
    """``(start, end, symbol)``: each function runs to the next one's start (numba
    does not record sizes), at least 16 and at most 1 MiB; the last one 64 KiB."""
    spans = []
    for i, (address, name) in enumerate(functions):
        end = functions[i + 1][0] if i + 1 < len(functions) else address + 65536
        spans.append((address, address + max(min(end - address, 1 << 20), 16), name))
    return spans


def write_perf_map(functions: list[tuple[int, str]], path: Path) -> None:
    """perf's map of JIT code (``start size name`` in hex)."""
    with path.open("w") as out:
        for start, end, name in function_spans(functions):
            out.write(f"{start:x} {end - start:x} {name}\n")


class SymbolTable:
    """Addresses to compiled functions' short names (the spans of the perf map)."""

    def __init__(self, functions: list[tuple[int, str]]):
        spans = function_spans(functions)
        self.starts = [start for start, _, _ in spans]
        self.ends = [end for _, end, _ in spans]
        self.names = [short_name(name) for _, _, name in spans]

    def __call__(self, address: int) -> str | None:
        i = bisect.bisect_right(self.starts, address) - 1
        if i >= 0 and address < self.ends[i]:
            return self.names[i]
        return None


def scene_and_state(args):
    import taichi_slider as ts
    from taichi_slider.solvers.registry import make_engine

    scene = ts.Scene(
        dim=args.dim,
        size=args.size,
        bc="periodic",
        mu=args.mu,
        dt=1.0,
        t_end=1.0,
        realizations=1,
        seed=args.seed,
        integrator="exact",
    )
    state = None
    if args.phase == "steady" and args.state is not None:
        import numpy as np

        from taichi_slider.model.initial import State

        with np.load(args.state) as saved:
            state = State(saved["x"][:1], saved["v"][:1], saved["slipping"][:1])
        if state.x.shape != scene.shape:
            raise SystemExit(f"{args.state}: a state of shape {state.x.shape}")
    elif args.phase == "steady":
        md = make_engine(scene.replace(integrator="verlet", dt=0.025))
        md.compile()
        md.advance(int(round(args.steady_from / 0.025)))
        state = md.get_state()
    return scene, state


def parse_samples(perf_data: Path, symbols: SymbolTable):
    """Samples per function, and per caller of the reference counts (the first
    address of a compiled function in the sample's stack copy)."""
    process = subprocess.Popen(
        ["perf", "script", "-D", "-i", str(perf_data)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert process.stdout is not None
    own: collections.Counter[str] = collections.Counter()
    callers: collections.Counter[str] = collections.Counter()
    raw = bytearray()
    stack_at = None
    pending_ip = None
    for line in process.stdout:
        if line.startswith(".  "):
            m = re.match(r"\.\s+[0-9a-f]{4}:\s+((?:[0-9a-f]{2} )+)", line)
            if m:
                raw += bytes(int(x, 16) for x in m.group(1).split())
            continue
        if "PERF_RECORD_SAMPLE" in line:
            m = re.search(r": (0x[0-9a-f]+) period", line)
            pending_ip = int(m.group(1), 16) if m else None
            record, raw = bytes(raw), bytearray()
            stack_at = None
            continue
        m = re.match(r"\.\.\. ustack: size (\d+), offset (0x[0-9a-f]+)", line)
        if m and pending_ip is not None:
            stack_at = (int(m.group(2), 16), int(m.group(1)), record)
            continue
        m = re.match(r"\s+[0-9a-f]+ (\S+)", line)  # the sample's first frame
        if m and pending_ip is not None:
            name = symbols(pending_ip) or m.group(1).split("+")[0]
            own[name] += 1
            if name in REFCOUNTS and stack_at is not None:
                offset, size, record = stack_at
                caller = "unknown"
                for at in range(offset, min(offset + size + 8, len(record) - 7), 8):
                    found = symbols(int.from_bytes(record[at : at + 8], "little"))
                    if found and found not in REFCOUNTS:
                        caller = found
                        break
                callers[caller] += 1
            pending_ip = None
    process.wait()
    return own, callers


def write_json(args, seconds, counts, **profile) -> None:
    """The run and its profile to ``--json`` (if given)."""
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        run = {"args": vars(args) | {"json": str(args.json)}, "seconds": seconds}
        args.json.write_text(json.dumps(run | {"events": counts} | profile, indent=1))


def profile_python(args) -> int:
    """The 2D solver's Python loop under cProfile: functions by their own time."""
    import cProfile
    import pstats

    from taichi_slider.solvers.registry import make_engine

    scene, state = scene_and_state(args)
    make_engine(scene.replace(size=4)).compile()
    engine = make_engine(scene, state=state)
    profile = cProfile.Profile()
    start = time.perf_counter()
    units = int(round(args.t))
    chunk = units if args.chunk is None else args.chunk
    profile.enable()
    for done in range(0, units, chunk):
        engine.advance(min(chunk, units - done))
    profile.disable()
    seconds = time.perf_counter() - start
    counts = engine.event_counts
    events = counts.get("stick", 0) + counts.get("slip", 0)
    print(
        f"2D {args.size} x {args.size} periodic, mu = {args.mu:g}, {args.phase}, "
        f"{args.t:g} time units: {seconds:.2f} s, {events} events, "
        f"{counts.get('searches', 0)} searches"
    )
    stats = pstats.Stats(profile).stats  # (file, line, name) -> (cc, nc, tt, ct, ...)
    rows = sorted(stats.items(), key=lambda kv: -kv[1][2])[: args.top]
    print("\n| function | calls | own time | share |\n| --- | --- | --- | --- |")
    for (file, line, name), (_cc, calls, own, _cum, _callers) in rows:
        where = f"{Path(file).name}:{line}" if line else file
        print(f"| {name} ({where}) | {calls} | {own:.3f} s | {100 * own / seconds:.1f}% |")
    own_seconds = {f"{f}:{ln}({n})": v[2] for (f, ln, n), v in rows}
    write_json(args, seconds, counts, own_seconds=own_seconds)
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phase", choices=("transient", "steady"), default="transient")
    parser.add_argument("--dim", type=int, choices=(1, 2), default=1)
    parser.add_argument("--size", type=int, help="blocks (2D: per side; 4096, 2D 64)")
    parser.add_argument("--mu", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--t", type=float, help="span (default 1000, steady 20000)")
    parser.add_argument("--steady-from", type=float, default=3000.0)
    parser.add_argument(
        "--state",
        type=Path,
        help="steady: start from this .npz's first realization (x, v, slipping: "
        "bench/exact_cost.py --state-cache) instead of running MD",
    )
    parser.add_argument(
        "--chunk",
        type=int,
        help="advance in steps of this many time units, as a run recording that "
        "often does (default: the span at once)",
    )
    parser.add_argument(
        "--cprofile", action="store_true", help="2D: cProfile of the Python side"
    )
    parser.add_argument("--frequency", type=int, default=4000, help="samples per second")
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if args.size is None:
        args.size = 4096 if args.dim == 1 else 64
    if args.t is None:
        spans = {1: (1000.0, 20000.0), 2: (20.0, 100.0)}[args.dim]
        args.t = spans[0] if args.phase == "transient" else spans[1]
    if args.dim == 2 and args.cprofile:
        return profile_python(args)
    if shutil.which("perf") is None:
        parser.error("needs Linux perf on PATH (Debian: apt-get install linux-perf)")

    with tempfile.TemporaryDirectory(prefix="exact_profile_") as tmp:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")  # names kept
        from taichi_slider.solvers.exact import (
            correction,
            heap,
            loop,
            modes,
            refine,
            search,
            series,
            taylor,
        )
        from taichi_slider.solvers.registry import make_engine

        scene, state = scene_and_state(args)
        print("compiling the exact solver (a fresh numba cache) ...", flush=True)
        make_engine(scene.replace(size=16)).compile()
        engine = make_engine(scene, state=state)
        modules = (correction, heap, loop, modes, refine, search, series, taylor)
        functions = compiled_functions(modules)
        map_path = Path(f"/tmp/perf-{os.getpid()}.map")
        write_perf_map(functions, map_path)
        symbols = SymbolTable(functions)
        perf_data = Path(tmp) / "perf.data"
        perf = subprocess.Popen(
            ["perf", "record", "-q", "-F", str(args.frequency), "--call-graph",
             "dwarf,64", "-o", str(perf_data), "-p", str(os.getpid())],
        )  # fmt: skip
        time.sleep(1.0)  # perf attaches
        start = time.perf_counter()
        units = int(round(args.t))
        chunk = units if args.chunk is None else args.chunk
        for done in range(0, units, chunk):
            engine.advance(min(chunk, units - done))
        seconds = time.perf_counter() - start
        perf.send_signal(signal.SIGINT)
        perf.wait()
        own, callers = parse_samples(perf_data, symbols)
        map_path.unlink(missing_ok=True)

    counts = engine.event_counts
    events = counts.get("stick", 0) + counts.get("slip", 0)
    total = sum(own.values())
    refcounts = sum(own[k] for k in REFCOUNTS)
    print(
        f"{args.dim}D {args.size} periodic, mu = {args.mu:g}, {args.phase}, {args.t:g} time units"
        f": {seconds:.2f} s, {events} events, {counts.get('searches', 0)} searches, "
        f"{total} samples"
    )
    print("\n| function | share of the samples |\n| --- | --- |")
    for name, n in own.most_common(args.top):
        print(f"| {name} | {100 * n / total:.1f}% |")
    print(
        f"\nreference counts: {100 * refcounts / max(total, 1):.1f}% of the samples, "
        f"by caller:\n\n| caller | share of the reference counts |\n| --- | --- |"
    )
    for name, n in callers.most_common(args.top):
        print(f"| {name} | {100 * n / max(refcounts, 1):.1f}% |")
    write_json(args, seconds, counts, samples=dict(own), refcount_callers=dict(callers))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
