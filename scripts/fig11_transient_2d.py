"""Fig. 11: stuck fraction Cs(T) of a 64 x 64 array for mu = 0.4 .. 4.

The figure of ``fig2_transient.py --scene fig11`` (taichi_slider/scenes/fig11.toml):
this name runs it, with the same options.

    python scripts/fig11_transient_2d.py [--quick] [--out-dir media]
"""

import sys

from fig2_transient import main

if __name__ == "__main__":
    main(["--scene", "fig11"] + sys.argv[1:])
