"""The ``taichi-slider`` commands: each takes the parsed arguments and returns the
exit status (:data:`COMMANDS`); thin over the Python API."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from ..model.limits import (
    MemoryLimitError,
    check_picture,
    check_scene,
    scene_bytes,
)
from ..model.scene import Scene
from .errors import CliError, Interrupted
from .scene_args import as_flags, flag_of, scene_file, scene_from_args

_LOG = logging.getLogger(__name__)


def default_out(scene: Scene) -> Path:
    """``runs/1d-N4096-periodic-mu2-verlet-seed0-20261213-074500``."""
    import datetime

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / (
        f"{scene.dim}d-{'N' if scene.dim == 1 else 'L'}{scene.size}-"
        f"{scene.bc}-mu{scene.mu:g}-{scene.integrator}-seed{scene.seed}-"
        f"{stamp}"
    )


def default_sweep_out(sweep_file: str) -> Path:
    """``runs/sweeps/<file name>``: a sweep's folder without ``--out``."""
    return Path("runs") / "sweeps" / Path(sweep_file).stem


def default_check_dt_json(scene: str | None) -> Path:
    """``runs/check-dt/<scene>.json``: check-dt's result without ``--json``."""
    return Path("runs") / "check-dt" / f"{Path(scene).stem if scene else 'scene'}.json"


def describe(scene: Scene) -> str:
    """The scene in a few words, for ``--dry-run``: ``1D 4096 periodic, mu = 2,
    verlet dt = 0.025, T = 1000, 1 realization``."""
    size = str(scene.size) if scene.dim == 1 else f"{scene.size}x{scene.size}"
    count = scene.realizations
    return (
        f"{scene.dim}D {size} {scene.bc}, mu = {scene.mu:g}, {scene.integrator} "
        f"dt = {scene.dt:g}, T = {scene.t_end:g}, {count} "
        f"realization{'' if count == 1 else 's'}"
    )


def check_inputs(scene: Scene) -> None:
    """What a dry run reads beyond the scene, as the run would: the initial file
    (``initial = "file"``), read and checked in full; ``ValueError`` in one line."""
    if scene.initial == "file":
        from ..model.initial import file_state

        file_state(scene)


def _cmd_run(args: argparse.Namespace) -> int:
    from ..io.lock import OutputLock
    from ..io.outputs import check_output
    from ..solvers.protocol import SimulationError
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    _LOG.debug("scene: %s", scene.to_dict())
    check_scene(scene)  # before any work, --dry-run included
    out = Path(args.out) if args.out else default_out(scene)
    checkpoint = None
    if args.checkpoint_every is not None:
        if not 0 < args.checkpoint_every < float("inf"):
            raise CliError(
                f"--checkpoint-every {args.checkpoint_every:g}: must be a finite time > 0"
            )
        if not args.out:
            raise CliError(
                "--checkpoint-every needs --out: the same command must find "
                "the checkpoint again"
            )
        checkpoint = out.with_name(f"{out.name}.checkpoint.npz")
    check_output(out, overwrite=args.overwrite, kind="run")  # before any work
    if checkpoint is not None:
        from ..run.checkpoint import check_checkpoint_path

        check_checkpoint_path(checkpoint)
    if args.dry_run:
        check_inputs(scene)
        print(f"would run: {describe(scene)} -> {out}")
        return 0
    with OutputLock(out):
        arch = init(args.arch)
        if checkpoint is not None and checkpoint.exists():
            _LOG.info("taichi-slider: resuming from %s", checkpoint)
        try:
            run = _simulate_quietly(scene, args, checkpoint)
        except SimulationError as exc:
            print(f"taichi-slider: simulation failed: {exc}", file=sys.stderr)
            return 3
        except KeyboardInterrupt as exc:
            kept = (
                f"; {checkpoint} resumes it (same command)"
                if checkpoint is not None and checkpoint.exists()
                else "; nothing written (--checkpoint-every makes a run resumable)"
            )
            raise Interrupted(getattr(exc, "signal_name", "SIGINT"), kept) from None
        run.info["command"] = " ".join(["taichi-slider"] + list(args.argv))
        run.save(out, overwrite=args.overwrite)
        if checkpoint is not None:
            checkpoint.unlink(missing_ok=True)
    _report_run(run, out, arch, quiet=args.quiet)
    return 0


def _simulate_quietly(scene: Scene, args: argparse.Namespace, checkpoint: Path | None):
    """``simulate`` with the CLI's options; the accuracy warning is reported after."""
    import warnings

    from ..run.simulate import AccuracyWarning, simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        return simulate(
            scene,
            stepping=args.stepping,
            progress=args.progress,
            checkpoint=checkpoint,
            checkpoint_every=args.checkpoint_every,
        )


def _report_run(run, out: Path, arch: str, quiet: bool = False) -> None:
    """The one line that says what was written (not with ``-q``), and the
    warnings."""
    scene = run.scene
    s = run.summary()
    _LOG.debug(
        "compile %.2f s, stepping %.2f s, wall %.2f s",
        run.info.get("compile_seconds", 0.0),
        s["stepping_seconds"],
        s["wall_seconds"],
    )
    events = run.info.get("events")
    cost = (
        f"{events['stick'] + events['slip']} events in {s['stepping_seconds']:.1f} s"
        if events
        else f"{s['block_updates_per_second'] / 1e6:.1f} M block-updates/s"
    )
    where = "numpy" if events else arch
    _say(
        quiet,
        f"wrote {out}: {scene.dim}D size {scene.size} x {scene.realizations} "
        f"realizations to T = {s['t_final']:g} on {where} ({run.info['stepping']}); "
        f"stuck fraction {s['stuck_fraction_final_mean']:.4f} +- "
        f"{s['stuck_fraction_final_std']:.4f}; energy change "
        f"{s['energy_relative_change']:.3g}; {cost}",
    )
    for message in run.info.get("warnings", []):
        print(f"taichi-slider: warning: {message}", file=sys.stderr)


RENDER_FLAGS = {
    "kind": "kind",
    "color": "color",
    "scale": "scale",
    "columns": "columns",
    "frames": "frames",
    "fps": "fps",
    "times": "times",
    "mu_list": "mu",
    "realization": "realization",
    "caption": "caption",
}


def _cmd_render(args: argparse.Namespace) -> int:
    from ..render import RenderSpec, render
    from ..render.spec import resolve_kind
    from ..solvers.taichi.runtime import init

    if args.out and len(args.scenes) > 1:
        raise CliError("--out names one file: give one scene, or use --out-dir")
    jobs: list[tuple[Scene, Any, Path]] = []
    flags = {
        field: "--no-caption" if flag == "caption" else flag_of(flag)
        for flag, field in RENDER_FLAGS.items()
        if getattr(args, flag, None) is not None
    }
    for name in args.scenes:
        source = scene_file(name)
        scene = scene_from_args(args, source)
        spec = RenderSpec.from_toml(source)
        changes = {field: getattr(args, flag) for flag, field in RENDER_FLAGS.items()}
        try:
            spec = spec.replace(**{f: v for f, v in changes.items() if f in flags})
            if args.out:
                path = Path(args.out)
            elif spec.output:
                path = _inside(Path(args.out_dir), spec.output, name)
            else:
                raise CliError(f"{name}: no [render] output name; give --out FILE")
            kind = resolve_kind(scene, spec, path)  # every job is checked first
            check_picture(scene, spec.replace(output=path.name), kind)
        except MemoryLimitError:
            raise
        except ValueError as exc:
            raise CliError(as_flags(str(exc), "RenderSpec", flags)) from None
        if args.out:
            # The provenance (PNG text, animation sidecar) names the file written.
            spec = spec.replace(output=path.name)
        _check_picture(path, args.overwrite, [p for _, _, p in jobs])
        _LOG.debug("%s -> %s: scene %s, render %s", name, path, scene.to_dict(), spec)
        jobs.append((scene, spec, path))
        if args.dry_run:
            check_inputs(scene)
            print(f"would render: {describe(scene)}, {kind} -> {path}")
    if args.dry_run:
        return 0
    init(args.arch)
    command = " ".join(["taichi-slider"] + list(args.argv))
    for scene, spec, path in jobs:
        written = render(
            scene,
            spec,
            path,
            progress=args.progress,
            command=command,
            overwrite=args.overwrite,
        )
        _say(args.quiet, f"wrote {written}")
    return 0


def _inside(folder: Path, name: str, source: str) -> Path:
    """``folder / name``, refused unless it stays inside ``folder`` (a scene file
    names its picture; it cannot send it elsewhere)."""
    path = folder / name
    root = folder.resolve()
    if (
        Path(name).is_absolute()
        or ".." in Path(name).parts
        or not path.resolve().is_relative_to(root)
    ):
        raise CliError(
            f"{source}: [render] output = {name!r} is outside the output "
            f"folder {folder}: give a name inside it, or --out FILE"
        )
    return path


def _check_picture(path: Path, overwrite: bool, earlier: list[Path]) -> None:
    """An existing picture is replaced only with --overwrite and only if ours (an
    animation's sidecar likewise, :func:`~taichi_slider.io.pictures.check_sidecar`);
    two scenes never write one file."""
    from ..io.outputs import check_output

    if path.resolve() in {p.resolve() for p in earlier}:
        raise CliError(f"{path}: two scenes render to the same file")
    check_output(path, overwrite=overwrite, kind="picture")


def _cmd_view(args: argparse.Namespace) -> int:
    from ..render.viewer import NoWindow, Viewer
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    if args.web:
        return _serve_web(scene, args)
    if args.port is not None or args.host is not None:
        raise CliError("--port and --host go with --web")
    init(args.arch)
    try:
        viewer = Viewer(
            scene,
            scale=args.scale,
            steps_per_frame=args.steps_per_frame,
            frames_dir=args.frames_dir,
        )
    except NoWindow as exc:  # no Vulkan, or no display
        print(f"taichi-slider: error: {exc}", file=sys.stderr)
        return 2
    viewer.run()
    return 0


def _cmd_sweep(args) -> int:
    from ..io.lock import OutputLock
    from ..run.workers import WorkersLost
    from ..solvers.protocol import SimulationError
    from ..sweep import Sweep, check_sweep_output, run_sweep, written

    if args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be >= 1")
    if args.workers > 1 and args.scheduler:
        raise CliError("--workers and --scheduler: give one")
    security = _security(args)
    # Every point validated first (a bar over them where there are many).
    sweep = Sweep.from_toml(args.sweep_file, progress=args.progress)
    at_once = 1 if args.scheduler else min(args.workers, len(sweep.points))
    largest = max(sweep.points, key=lambda point: scene_bytes(point.scene, sweep.until))
    check_scene(largest.scene, copies=at_once, until=sweep.until)  # the others: less
    out = Path(args.out) if args.out else default_sweep_out(args.sweep_file)
    check_sweep_output(sweep, out, args.overwrite)  # before anything is written
    if args.dry_run:
        names = ", ".join(sweep.names)
        print(f"would sweep: {len(sweep.points)} point(s) of {names} -> {out}")
        return 0
    _LOG.info("sweep %s: %d point(s) into %s", args.sweep_file, len(sweep.points), out)
    with OutputLock(out):
        try:
            rows = run_sweep(
                sweep,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                arch=args.arch,
                progress=args.progress,
                log=_sweep_log(args.progress),
                overwrite=args.overwrite,
                security=security,
            )
        except SimulationError as exc:
            print(f"taichi-slider: simulation failed: {exc}", file=sys.stderr)
            return 3
        except WorkersLost as exc:
            print(
                f"taichi-slider: error: {exc}; finished points and checkpoints kept "
                f"in {out}: the same command resumes",
                file=sys.stderr,
            )
            return 4
        except KeyboardInterrupt as exc:
            raise Interrupted(
                getattr(exc, "signal_name", "SIGINT"),
                f"; finished points and checkpoints kept in {out}: the "
                f"same command resumes",
            ) from None
    for row in rows:
        _LOG.debug(
            "%s: Cs_f %.4f +- %.4f, mean cluster size %.3g, %.1f s",
            row["key"],
            row["cs_f_mean"],
            row["cs_f_std"],
            row["mean_cluster_size"],
            row["wall_seconds"],
        )
    _say(args.quiet, f"wrote {out}/{written(out)}")
    return 0


def _cmd_check_dt(args: argparse.Namespace) -> int:
    import json

    from ..checkdt import check_dt
    from ..io.lock import OutputLock
    from ..io.outputs import write_text_atomically
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    check_scene(scene)
    path = Path(args.json) if args.json else default_check_dt_json(args.scene)
    if path.is_dir() or (path.exists() and not args.overwrite):
        raise CliError(
            f"{path} exists (use --overwrite to replace it)"
            if not path.is_dir()
            else f"{path} is a folder: give a file"
        )
    if args.dry_run:
        check_inputs(scene)
        print(
            f"would check dt: {describe(scene)} at dt, dt/2 and reference "
            f"{args.reference} -> {path}"
        )
        return 0
    with OutputLock(path):
        init(args.arch)
        result = check_dt(
            scene,
            reference=args.reference,
            progress=args.progress,
            log=_sweep_log(args.progress),
            exact_limit=args.exact_limit,
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(result.to_dict(), indent=2, allow_nan=False, default=str)
        write_text_atomically(path, text + "\n")
    _say(args.quiet, result.table())
    verdict = "converged" if result.converged else "dt-dependent"
    # A hybrid's runs are hybrids: the step checked is the part's before the switch.
    method = f"{scene.integrator}, exact from {scene.exact_from}" if scene.hybrid else ""
    _say(
        args.quiet,
        f"\n{verdict}: dt = {scene.dt:g} ({method or scene.integrator}); wrote {path}",
    )
    return 0 if result.converged else 1


def _serve_web(scene: Scene, args: argparse.Namespace) -> int:
    """``view --web``: the live view served to browsers until Ctrl-C."""
    from ..render.viewer import refuse_exact
    from ..solvers.taichi.runtime import init

    refuse_exact(scene)
    port = 8765 if args.port is None else args.port
    if not 0 <= port <= 65535:
        raise CliError(f"--port {port}: allowed 0 .. 65535 (0 picks a free one)")
    if args.scale is not None and not 1 <= args.scale <= 64:
        raise CliError(f"--scale {args.scale}: allowed 1 .. 64")
    if not 1 <= args.steps_per_frame <= 500:
        raise CliError(f"--steps-per-frame {args.steps_per_frame}: allowed 1 .. 500")
    try:
        from ..live.server import serve
    except ImportError as exc:
        raise CliError(
            f"--web needs tornado ({exc}): pip install 'taichi-slider[web]'"
        ) from None
    init(args.arch)
    try:
        return serve(
            scene,
            host=args.host or "127.0.0.1",
            port=port,
            scale=args.scale,
            steps_per_frame=args.steps_per_frame,
            frames_dir=args.frames_dir,
        )
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signal_name", "SIGINT")
        raise Interrupted(name, ": the live server stopped") from None


def _sweep_log(progress: bool):
    """One line per finished point: an INFO record, which :func:`main` prints above
    the progress bar (``tqdm.write``) unless ``-q``."""
    return _LOG.info


def _say(quiet: bool, text: str) -> None:
    """A result line on stdout, unless ``-q``."""
    if not quiet:
        print(text)


def _security(args):
    """Dask's TLS settings from --tls-*, or None (Dask's own configuration)."""
    given = [args.tls_ca_file, args.tls_cert, args.tls_key]
    if not any(given):
        return None
    if not all(given):
        raise CliError("--tls-ca-file, --tls-cert and --tls-key go together")
    if not (args.scheduler or "").startswith("tls://"):
        raise CliError("--tls-* need a tls:// --scheduler")
    for name in given:
        if not Path(name).is_file():
            raise CliError(f"{name}: no such file")
    from distributed import Security

    return Security(
        tls_ca_file=args.tls_ca_file,
        tls_client_cert=args.tls_cert,
        tls_client_key=args.tls_key,
        require_encryption=True,
    )


#: The function of each command.
COMMANDS = {
    "check-dt": _cmd_check_dt,
    "run": _cmd_run,
    "render": _cmd_render,
    "view": _cmd_view,
    "sweep": _cmd_sweep,
}
