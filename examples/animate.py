"""An animated GIF of a walk (stick figure, muscles, GRF arrows).

    python examples/animate.py [OUT_FILE] [SECONDS]

The command line: python -m neuromech.animate --participant WBDS01 --duration 5 --out walk.gif
"""

import sys

from neuromech.animate import main

out = sys.argv[1] if len(sys.argv) > 1 else "out/walk.gif"
seconds = sys.argv[2] if len(sys.argv) > 2 else "5"
sys.exit(main(["--participant", "WBDS01", "--duration", seconds, "--fps", "10", "--out", out]))
