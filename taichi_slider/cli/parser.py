"""The ``taichi-slider`` command line's parser: its commands, their flags and help
(the scene's flags come from the field table, :mod:`.scene_args`)."""

from __future__ import annotations

import argparse

from ..model.scene import INTEGRATOR_NOTES
from ..render.paint import MODES
from ..render.spec import KINDS
from ..solvers.taichi.runtime import ARCHS
from .scene_args import add_scene_flags


class HelpFormatter(
    argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter
):
    """Descriptions as written, and every default that is set shown in ``--help``."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False, True) or action.default is argparse.SUPPRESS:
            return action.help or ""
        return super()._get_help_string(action) or ""


SCENE_HELP = "scene TOML file, or a shipped scene's name (see render --help); optional"


def _shipped() -> str:
    """The shipped scenes' names, comma-separated (for ``render --help``)."""
    from ..scenes import names

    return ", ".join(names())


def integrator_help() -> str:
    """``run --help``'s list of the integrators and the accuracy levels."""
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
    """The ``taichi-slider`` parser: one subcommand per command of
    :data:`taichi_slider.cli.commands.COMMANDS`."""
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


def add_dry_run(parser: argparse.ArgumentParser, what: str) -> None:
    """``--dry-run``: check everything the command would check, print what would
    run, and stop before simulating or writing anything."""
    parser.add_argument(
        "--dry-run",
        dest="dry_run",
        action="store_true",
        help=f"check the input and the output path, print one line saying what "
        f"{what} would be, and exit 0 without simulating or writing anything",
    )


def _exact_limit(text: str) -> float:
    """``--exact-limit``'s value in seconds (``math.inf`` for ``off``)."""
    import math

    from ..checkdt import exact_limit_from

    try:
        seconds = exact_limit_from(text, "--exact-limit")
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return math.inf if seconds is None else seconds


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
    add_scene_flags(check, recording=True)
    check.add_argument(
        "--reference",
        choices=("rk4", "exact", "none"),
        default="rk4",
        help="the third setting (rk4: RK4 at dt/4)",
    )
    check.add_argument(
        "--exact-limit",
        metavar="MINUTES",
        type=_exact_limit,
        help="with --reference exact: stop with a message when its run is projected "
        "or found to take longer than this (a number of minutes, or 'off'; default "
        "the environment's TAICHI_SLIDER_EXACT_LIMIT, else 30)",
    )
    check.add_argument(
        "--json", help="JSON file for the result (default runs/check-dt/<scene>.json)"
    )
    check.add_argument(
        "--overwrite", action="store_true", help="replace an existing --json file"
    )
    add_dry_run(check, "the check")
    check.add_argument("--no-progress", dest="progress", action="store_false")


def _add_run_parser(sub) -> None:
    run = sub.add_parser(
        "run",
        help="simulate a scene and write its run directory",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
        description="Simulate a scene (a TOML file, flags, or both: flags override the "
        "file) and write summary.json, series.npz and state.npz into --out.",
        epilog=integrator_help(),
    )
    run.add_argument("scene", nargs="?", help=SCENE_HELP)
    run.add_argument(
        "--out",
        help="output directory (must not exist or be empty, "
        "unless --overwrite); default runs/<scene>-<date>",
    )
    add_scene_flags(run, recording=True)
    run.add_argument(
        "--stepping",
        choices=("auto", "ensemble", "bands", "tiles", "lattice"),
        default="auto",
        help="engine stepping strategy",
    )
    run.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --out, if it is a run directory",
    )
    add_dry_run(run, "the run")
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
    add_dry_run(rend, "each picture")
    add_scene_flags(rend)
    rend.add_argument("--kind", choices=KINDS)
    rend.add_argument("--color", choices=MODES, help="stuck/slipping, velocity or energy")
    rend.add_argument("--scale", type=int, help="pixels per block")
    rend.add_argument("--columns", type=int, help="samples of a space-time diagram")
    rend.add_argument("--frames", type=int, help="frames of an animation")
    rend.add_argument("--fps", type=float, help="frame rate of an animation")
    rend.add_argument("--times", type=floats, help="panel times, comma-separated")
    rend.add_argument(
        "--mu-list",
        dest="mu_list",
        type=floats,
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
    add_dry_run(sweep, "the sweep (its number of points)")
    sweep.add_argument("--arch", choices=ARCHS, default="cpu", help="backend")
    sweep.add_argument("--no-progress", dest="progress", action="store_false")


def _add_view_parser(sub) -> None:
    view = sub.add_parser(
        "view",
        help="watch a scene live in a GGUI window (Vulkan) or, with --web, a browser",
        description="Watch a scene live in a GGUI window: pause/step, reset with a "
        "new seed, mu and speed sliders, colour modes, save frame. Needs Vulkan; "
        "without it, one line points to `render`. The exact solver is not offered "
        "(render it offscreen). With --web the view is a page in a browser.",
        formatter_class=HelpFormatter,
        allow_abbrev=False,
    )
    view.add_argument("scene", nargs="?", help=SCENE_HELP)
    add_scene_flags(view)
    view.add_argument("--scale", type=int, help="pixels per block")
    view.add_argument("--steps-per-frame", dest="steps_per_frame", type=int, default=20)
    view.add_argument(
        "--frames-dir",
        dest="frames_dir",
        default="out/frames",
        help="folder of the frames that 'save frame' writes (ignored by git)",
    )
    web = view.add_argument_group(
        "in a browser",
        "--web serves the live view to a page in any browser instead of a GGUI "
        "window (SSH, JupyterHub, containers; needs the web extra). Several pages may "
        "watch one simulation: the last command wins and every page follows it. The "
        "simulation runs while a page is open.",
    )
    web.add_argument(
        "--web",
        action="store_true",
        help="serve the view on a local web server; it prints the URL (with its "
        "token) and the ssh -L line to reach it from another machine",
    )
    web.add_argument(
        "--port",
        type=int,
        default=None,
        help="port of --web (default 8765; 0 picks a free one)",
    )
    web.add_argument(
        "--host",
        default=None,
        help="address --web listens on (default 127.0.0.1: this machine only; "
        "another one is warned about)",
    )


def floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected numbers separated by commas"
        ) from None
