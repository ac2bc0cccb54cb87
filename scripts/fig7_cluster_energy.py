"""Fig. 7: E_cl / (n+1)^3 against cluster size n, with eq. 19.

The figure of ``fig6_central_energy.py --scene fig7`` (taichi_slider/scenes/fig7.toml):
this name runs it, with the same options.

    python scripts/fig7_cluster_energy.py [--quick] [--out-dir media]
"""

import sys

from fig6_central_energy import main

if __name__ == "__main__":
    main(["--scene", "fig7"] + sys.argv[1:])
