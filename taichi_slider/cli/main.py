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

from .commands import (
    COMMANDS,
    default_check_dt_json,
    default_out,
    default_sweep_out,
)
from .errors import (
    CliError,
    Interrupted,
    exit_code,
    on_sigterm,
    os_error,
    threading_is_main,
    unrecognized,
)
from .parser import build_parser
from .scene_args import as_flags, scene_file, scene_from_args

__all__ = [
    "CliError",
    "as_flags",
    "build_parser",
    "default_check_dt_json",
    "default_out",
    "default_sweep_out",
    "main",
    "scene_file",
    "scene_from_args",
]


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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command of ``argv`` (default: the process's arguments) and return
    its exit status (the module docstring lists them)."""
    import signal

    from ..io.outputs import one_line_warnings

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    if extra:
        print(
            f"taichi-slider: error: {unrecognized(parser, args.command, extra)}",
            file=sys.stderr,
        )
        return 2
    args.argv = argv
    if args.quiet and hasattr(args, "progress"):
        args.progress = False
    one_line_warnings()
    restore_logging = _configure_logging(args)
    previous = signal.signal(signal.SIGTERM, on_sigterm) if threading_is_main() else None
    try:
        return COMMANDS[args.command](args)
    except Interrupted as exc:
        print(f"taichi-slider: {exc}", file=sys.stderr)
        return exit_code(exc.signal_name)
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signal_name", "SIGINT")
        print(f"taichi-slider: interrupted ({name})", file=sys.stderr)
        return exit_code(name)
    except (CliError, ValueError) as exc:
        message = " ".join(str(exc).split())
        print(f"taichi-slider: error: {message}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"taichi-slider: error: {os_error(exc)}", file=sys.stderr)
        return 2
    finally:
        restore_logging()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
