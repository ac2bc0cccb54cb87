"""``python -m taichi_slider``: the command line (``taichi-slider``)."""

import sys

from .cli.main import main

sys.exit(main())
