"""The figure scripts' command line: one parser, the same flags for every figure.

Only script-level input/output lives here; the runs, samples, panels and the files a
figure writes are in :mod:`taichi_slider.render.paper`, the physics in taichi_slider.
"""

import argparse


def parser(doc: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=doc.strip().splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=doc,
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="small sizes (seconds to minutes on 2 cores), for smoke tests",
    )
    p.add_argument(
        "--out-dir",
        default="out/figures",
        help="where the PNG and data go (default out/figures, ignored by git; "
        "--out-dir media refreshes the committed figures, on purpose only)",
    )
    p.add_argument("--arch", default="cpu", help="Taichi backend (default cpu)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument(
        "--cache",
        default="runs/cache",
        help="folder of cached steady runs, shared between figures",
    )
    return p
