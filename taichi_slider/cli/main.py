"""The ``taichi-slider`` command line: thin over the Python API.

Exit codes: 0 success; 2 bad input or an error of the file system (one line on
stderr naming the field or path; nothing half-written); 3 the simulation failed
(non-finite state); 130 interrupted by Ctrl-C (SIGINT), 143 by SIGTERM (one line;
finished work and the last checkpoint kept, temporaries removed).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..model.fields import EVERY_SCENE_COMMAND, FIELDS
from ..model.scene import INTEGRATOR_NOTES, Scene
from ..render.paint import MODES
from ..render.spec import KINDS
from ..solvers.taichi.runtime import ARCHS

_LOG = logging.getLogger("taichi_slider.cli.main")

# Scene field -> the type of its flag, for the fields that have one (the field table).
SCENE_FLAGS = {f.name: f.kind for f in FIELDS.values() if f.flag}


class HelpFormatter(
    argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter
):
    """Descriptions as written, and every default that is set shown in ``--help``."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False, True) or action.default is argparse.SUPPRESS:
            return action.help or ""
        return super()._get_help_string(action) or ""


class CliError(Exception):
    """Bad input: reported in one line, exit code 2."""


SCENE_HELP = "scene TOML file, or a shipped scene's name (see render --help); optional"


def _shipped() -> str:
    from ..scenes import names

    return ", ".join(names())


def _integrator_help() -> str:
    from ..model.methods import ACCURACY_LEVELS
    from ..model.scene import level_settings

    lines = ["integrators (--integrator):"]
    lines += [f"  {name:8s} {note}" for name, note in INTEGRATOR_NOTES.items()]
    lines += ["", "accuracy levels (--accuracy; explicit --integrator/--dtype/--dt win):"]
    for name, lv in ACCURACY_LEVELS.items():
        one, two = level_settings(name, 1), level_settings(name, 2)
        lines.append(
            f"  {name:12s} {lv.integrator} {lv.dtype}, dt {one['dt']:g} (1D) / "
            f"{two['dt']:g} (2D); energy error < {lv.energy_bound:.0e}; cost "
            f"{lv.cost:g}x figure"
            + (f", {lv.ns_per_update:g} ns/block-update" if lv.ns_per_update else "")
        )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    from .._version import __version__

    parser = argparse.ArgumentParser(
        prog="taichi-slider",
        description="Energy-conserving slider-block lattices (Morein & Turcotte 1998).",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--version", action="version", version=f"taichi-slider {__version__}"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run_parser(sub)
    _add_render_parser(sub)
    _add_sweep_parser(sub)
    _add_view_parser(sub)
    _add_check_dt_parser(sub)
    for command in sub.choices.values():
        _add_verbosity(command)
    return parser


def _add_verbosity(parser: argparse.ArgumentParser) -> None:
    loud = parser.add_mutually_exclusive_group()
    loud.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bar and no messages: only warnings and errors",
    )
    loud.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="more messages: the resolved scene, timings, every point's result",
    )


def _add_check_dt_parser(sub) -> None:
    check = sub.add_parser(
        "check-dt",
        help="is dt small enough? paired ensembles at dt, dt/2 and a reference",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
        description="Run the scene (a scene file, or a sweep file's [scene]; flags "
        "override) at its dt, at dt/2 and with a reference (RK4 at dt/4, or the exact "
        "solver), with the same seeds, over its horizon; print the paired differences "
        "of Cs_f, transient length, mean cluster size and energy change with their "
        "standard errors and a verdict per quantity, and write them as JSON. Exit "
        "status 0 when every quantity is converged, 1 otherwise.",
    )
    check.add_argument(
        "scene", nargs="?", help="scene or sweep TOML file, or a shipped scene's name"
    )
    _add_scene_flags(check, recording=True)
    check.add_argument(
        "--reference",
        choices=("rk4", "exact", "none"),
        default="rk4",
        help="the third setting (rk4: RK4 at dt/4)",
    )
    check.add_argument(
        "--json", help="JSON file for the result (default runs/check-dt/<scene>.json)"
    )
    check.add_argument(
        "--overwrite", action="store_true", help="replace an existing --json file"
    )
    check.add_argument("--no-progress", dest="progress", action="store_false")


def _add_run_parser(sub) -> None:
    run = sub.add_parser(
        "run",
        help="simulate a scene and write its run directory",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
        description="Simulate a scene (a TOML file, flags, or both: flags override the "
        "file) and write summary.json, series.npz and state.npz into --out.",
        epilog=_integrator_help(),
    )
    run.add_argument("scene", nargs="?", help=SCENE_HELP)
    run.add_argument(
        "--out",
        help="output directory (must not exist or be empty, "
        "unless --overwrite); default runs/<scene>-<date>",
    )
    _add_scene_flags(run, recording=True)
    run.add_argument(
        "--stepping",
        choices=("auto", "ensemble", "bands", "lattice"),
        default="auto",
        help="engine stepping strategy",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out, if it is a run directory",
    )
    run.add_argument(
        "--checkpoint-every",
        dest="checkpoint_every",
        type=float,
        metavar="T",
        help="checkpoint every T time units into "
        "OUT.checkpoint.npz; the same command resumes a killed run from it, "
        "bit for bit (needs --out)",
    )
    run.add_argument(
        "--no-progress", dest="progress", action="store_false", help="no progress bar"
    )


def _add_render_parser(sub) -> None:
    rend = sub.add_parser(
        "render",
        help="render scenes to PNG / GIF / MP4 (offscreen, no display)",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
        description="Run each scene and write its picture: a space-time diagram (1D, "
        ".png), panels at several times or a steady state per mu (2D, .png), "
        "or an animation (2D, .gif / .mp4). A scene file's [render] table "
        "sets the defaults; flags override them.",
    )
    rend.add_argument(
        "scenes",
        nargs="+",
        help="scene TOML file(s), or shipped scene name(s): " + _shipped(),
    )
    rend.add_argument("--out", help="output file (.png, .gif, .mp4); one scene only")
    rend.add_argument(
        "--out-dir",
        default="out",
        help="folder for the [render] output names (default out, ignored "
        "by git; --out-dir media --overwrite refreshes the committed "
        "pictures); a scene file cannot name a place outside it",
    )
    rend.add_argument(
        "--overwrite",
        action="store_true",
        help="replace existing pictures (only those taichi-slider wrote)",
    )
    _add_scene_flags(rend)
    rend.add_argument("--kind", choices=KINDS)
    rend.add_argument("--color", choices=MODES, help="stuck/slipping, velocity or energy")
    rend.add_argument("--scale", type=int, help="pixels per block")
    rend.add_argument("--columns", type=int, help="samples of a space-time diagram")
    rend.add_argument("--frames", type=int, help="frames of an animation")
    rend.add_argument("--fps", type=float, help="frame rate of an animation")
    rend.add_argument("--times", type=_floats, help="panel times, comma-separated")
    rend.add_argument(
        "--mu-list",
        dest="mu_list",
        type=_floats,
        help="energies of the steady panels, comma-separated",
    )
    rend.add_argument("--realization", type=int)
    rend.add_argument(
        "--no-caption",
        dest="caption",
        action="store_false",
        default=None,
        help="the bare painted pixels: no axes, titles, key or colour bar",
    )
    rend.add_argument("--no-progress", dest="progress", action="store_false")


def _add_sweep_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run a parameter sweep (resumable; local pool or Dask)",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
        description="Run every point of a sweep file (a [scene] table and a [sweep] "
        "table of lists: the grid) into --out: one run directory per point, "
        "then results.csv, results.nc and plots. Rerunning skips finished "
        "points and resumes interrupted ones from their checkpoints.",
    )
    sweep.add_argument("sweep_file", help="sweep TOML file")
    sweep.add_argument("--out", help="sweep directory (default runs/sweeps/<file name>)")
    sweep.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local worker processes (1: sequential)",
    )
    sweep.add_argument(
        "--scheduler",
        help="Dask scheduler address: tcp://host:port "
        "(unencrypted, unauthenticated: a trusted network only) or "
        "tls://host:port (with --tls-* or Dask's TLS configuration)",
    )
    sweep.add_argument(
        "--tls-ca-file", dest="tls_ca_file", help="CA certificate of a tls:// scheduler"
    )
    sweep.add_argument("--tls-cert", dest="tls_cert", help="client certificate (PEM)")
    sweep.add_argument("--tls-key", dest="tls_key", help="client private key (PEM)")
    sweep.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a sweep folder holding another sweep (the new one "
        "replaces it once complete)",
    )
    sweep.add_argument("--arch", choices=ARCHS, default="cpu", help="backend")
    sweep.add_argument("--no-progress", dest="progress", action="store_false")


def _add_view_parser(sub) -> None:
    view = sub.add_parser(
        "view",
        help="watch a scene live in a GGUI window (Vulkan)",
        description="Watch a scene live in a GGUI window: pause/step, reset with a "
        "new seed, mu and speed sliders, colour modes, save frame. Needs Vulkan; "
        "without it, one line points to `render`. The exact solver is not offered "
        "(render it offscreen).",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
    )
    view.add_argument("scene", nargs="?", help=SCENE_HELP)
    _add_scene_flags(view)
    view.add_argument("--scale", type=int, help="pixels per block")
    view.add_argument("--steps-per-frame", dest="steps_per_frame", type=int, default=20)
    view.add_argument(
        "--frames-dir",
        dest="frames_dir",
        default="out/frames",
        help="folder of the frames that 'save frame' writes (ignored by git)",
    )


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected numbers separated by commas"
        ) from None


def _add_scene_flags(parser: argparse.ArgumentParser, recording: bool = False) -> None:
    """The flags of the scene fields, from the field table (``recording``: with
    those of the commands that record a series, ``--record-interval``), and
    ``--arch``."""
    groups: dict[str, argparse._ActionsContainer] = {}
    for f in FIELDS.values():
        if not f.flag or (f.flag != EVERY_SCENE_COMMAND and not recording):
            continue
        where = parser if not f.group else groups.get(f.group)
        if where is None:
            where = groups[f.group] = parser.add_argument_group(f.group)
        options: dict[str, Any] = {"dest": f.name, "help": f.help}
        if f.kind is not str:
            options["type"] = f.kind
        if f.choices:
            options["choices"] = f.choices
        where.add_argument(_flag(f.name), **options)
    parser.add_argument("--arch", choices=ARCHS, default="cpu", help="backend")


def scene_file(name: str) -> Path:
    """A scene argument as a file: a path, or the name of a shipped scene
    (``patches``: :mod:`taichi_slider.scenes`); one line listing the shipped scenes
    otherwise."""
    from ..scenes import resolve

    try:
        return resolve(name)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def scene_from_args(args: argparse.Namespace, path=None) -> Scene:
    """The scene: the TOML file's fields (a path or a shipped scene's name),
    overridden by the flags given.  An error in a value that a flag gave names the
    flag (``--mu -1: ...``); one from the file names the field."""
    data: dict = {}
    path = path if path is not None else getattr(args, "scene", None)
    if path:
        data = Scene.from_toml(scene_file(path)).to_dict(explicit_only=True)
    given = {}
    for name in SCENE_FLAGS:
        value = getattr(args, name, None)
        if value is not None:
            data[name] = given[name] = value
    try:
        return Scene.from_dict(data)
    except ValueError as exc:
        raise CliError(as_flags(str(exc), "Scene", {n: _flag(n) for n in given})) from None


def _flag(field: str) -> str:
    """The flag of a field: ``t_end`` -> ``--t-end``."""
    return "--" + field.replace("_", "-")


def as_flags(message: str, owner: str, flags: dict[str, str]) -> str:
    """``message`` with ``Owner.field = value`` written ``--flag value`` for the
    fields that ``flags`` maps (field -> the flag the user typed)."""
    import re

    def flag(match: re.Match) -> str:
        name = flags.get(match.group(1))
        if name is None:
            return match.group(0)
        return name + (" " if match.group(2) else "")

    return re.sub(rf"\b{owner}\.(\w+)( = )?", flag, message)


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


def _cmd_run(args: argparse.Namespace) -> int:
    from ..io.outputs import OutputLock, check_output
    from ..solvers.protocol import SimulationError
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    _LOG.debug("scene: %s", scene.to_dict())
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
        field: "--no-caption" if flag == "caption" else _flag(flag)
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
            resolve_kind(scene, spec, path)  # every job is checked before any runs
        except ValueError as exc:
            raise CliError(as_flags(str(exc), "RenderSpec", flags)) from None
        if args.out:
            # The provenance (PNG text, animation sidecar) names the file written.
            spec = spec.replace(output=path.name)
        _check_picture(path, args.overwrite, [p for _, _, p in jobs])
        _LOG.debug("%s -> %s: scene %s, render %s", name, path, scene.to_dict(), spec)
        jobs.append((scene, spec, path))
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
    """An existing picture is replaced only with --overwrite and only if ours; two
    scenes never write one file."""
    from ..io.outputs import check_output

    if path.resolve() in {p.resolve() for p in earlier}:
        raise CliError(f"{path}: two scenes render to the same file")
    check_output(path, overwrite=overwrite, kind="picture")
    sidecar = Path(f"{path}.json")
    if path.suffix.lower() != ".png" and sidecar.exists() and not path.exists():
        raise CliError(f"{sidecar} exists without its animation: move it away first")


def _cmd_view(args: argparse.Namespace) -> int:
    from ..render.viewer import Viewer, VulkanMissing
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    init(args.arch)
    try:
        viewer = Viewer(
            scene,
            scale=args.scale,
            steps_per_frame=args.steps_per_frame,
            frames_dir=args.frames_dir,
        )
    except VulkanMissing as exc:
        print(f"taichi-slider: error: {exc}", file=sys.stderr)
        return 2
    viewer.run()
    return 0


def _cmd_sweep(args) -> int:
    from ..io.outputs import OutputLock
    from ..solvers.protocol import SimulationError
    from ..sweep import Sweep, check_sweep_output, run_sweep

    if args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be >= 1")
    if args.workers > 1 and args.scheduler:
        raise CliError("--workers and --scheduler: give one")
    security = _security(args)
    sweep = Sweep.from_toml(args.sweep_file)  # every point validated first
    out = Path(args.out) if args.out else default_sweep_out(args.sweep_file)
    check_sweep_output(sweep, out, args.overwrite)  # before anything is written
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
    _say(
        args.quiet,
        f"wrote {out}/results.csv ({len(rows)} points), results.nc, cs_f.png, "
        f"cluster_size.png",
    )
    return 0


def _cmd_check_dt(args: argparse.Namespace) -> int:
    import json

    from ..checkdt import check_dt
    from ..io.outputs import OutputLock, write_text_atomically
    from ..solvers.taichi.runtime import init

    scene = scene_from_args(args)
    path = Path(args.json) if args.json else default_check_dt_json(args.scene)
    if path.is_dir() or (path.exists() and not args.overwrite):
        raise CliError(
            f"{path} exists (use --overwrite to replace it)"
            if not path.is_dir()
            else f"{path} is a folder: give a file"
        )
    with OutputLock(path):
        init(args.arch)
        result = check_dt(
            scene,
            reference=args.reference,
            progress=args.progress,
            log=_sweep_log(args.progress),
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(result.to_dict(), indent=2, allow_nan=False, default=str)
        write_text_atomically(path, text + "\n")
    _say(args.quiet, result.table())
    verdict = "converged" if result.converged else "dt-dependent"
    _say(args.quiet, f"\n{verdict}: dt = {scene.dt:g} ({scene.integrator}); wrote {path}")
    return 0 if result.converged else 1


def _sweep_log(progress: bool):
    """One line per finished point: an INFO record, which :func:`main` prints above
    the progress bar (``tqdm.write``) unless ``-q``."""
    return _LOG.info


def _say(quiet: bool, text: str) -> None:
    """A result line on stdout, unless ``-q``."""
    if not quiet:
        print(text)


def _configure_logging(args: argparse.Namespace):
    """Show the package's log records on stderr above the progress bars, at the
    level of ``-q`` (warnings), the default (info) or ``-v`` (debug); returns the
    function that undoes it."""
    from ..io.progress import TqdmHandler

    logger = logging.getLogger("taichi_slider")
    handler = TqdmHandler()
    before = (logger.level, logger.propagate)
    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    logger.setLevel(
        logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    )
    logger.propagate = False
    logger.addHandler(handler)

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(before[0])
        logger.propagate = before[1]

    return restore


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


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: reported in one line, exit 130 or 143."""

    def __init__(self, signal_name: str, detail: str = ""):
        super().__init__(f"interrupted ({signal_name}){detail}")
        self.signal_name = signal_name


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that cleanup runs as for Ctrl-C."""

    signal_name = "SIGTERM"


def _on_sigterm(signum, frame):
    raise _Terminated()


def _os_error(exc: OSError) -> str:
    """One line for an error of the file system, naming the path."""
    where = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{where} -> {exc.filename2}"
    text = exc.strerror or str(exc)
    return f"{where}: {text}" if where else " ".join(text.split())


COMMANDS = {
    "check-dt": "_cmd_check_dt",
    "run": "_cmd_run",
    "render": "_cmd_render",
    "view": "_cmd_view",
    "sweep": "_cmd_sweep",
}


def main(argv: Sequence[str] | None = None) -> int:
    import signal

    from ..io.outputs import one_line_warnings

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    if extra:
        print(
            f"taichi-slider: error: {_unrecognized(parser, args.command, extra)}",
            file=sys.stderr,
        )
        return 2
    args.argv = argv
    if args.quiet and hasattr(args, "progress"):
        args.progress = False
    one_line_warnings()
    restore_logging = _configure_logging(args)
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if threading_is_main() else None
    try:
        return globals()[COMMANDS[args.command]](args)
    except Interrupted as exc:
        print(f"taichi-slider: {exc}", file=sys.stderr)
        return 143 if exc.signal_name == "SIGTERM" else 130
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signal_name", "SIGINT")
        print(f"taichi-slider: interrupted ({name})", file=sys.stderr)
        return 143 if name == "SIGTERM" else 130
    except (CliError, ValueError) as exc:
        message = " ".join(str(exc).split())
        print(f"taichi-slider: error: {message}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"taichi-slider: error: {_os_error(exc)}", file=sys.stderr)
        return 2
    finally:
        restore_logging()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _unrecognized(parser: argparse.ArgumentParser, command: str, extra: list) -> str:
    """One line for arguments the command does not know, with the closest flag it
    does know ("did you mean")."""
    import difflib

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    known = [o for a in sub.choices[command]._actions for o in a.option_strings]
    parts = []
    for word in extra:
        flag = word.split("=", 1)[0]
        close = (
            difflib.get_close_matches(flag, known, n=1, cutoff=0.5)
            if flag.startswith("-")
            else []
        )
        parts.append(f"{word} (did you mean {close[0]}?)" if close else word)
    return (
        f"{command}: unrecognized argument(s): {', '.join(parts)}; see "
        f"taichi-slider {command} --help"
    )


def threading_is_main() -> bool:
    """Signal handlers can only be set from the main thread."""
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
