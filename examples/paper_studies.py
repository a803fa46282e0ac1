"""The paper's tables and figures from the committed optima (results/): every item, or a few.

    python examples/studies.py [OUT_DIR] [SECONDS] [ITEMS]

The command line: python -m studies.run_all --results results --out out/studies
"""

import sys

from studies.run_all import main

out = sys.argv[1] if len(sys.argv) > 1 else "out/studies"
argv = ["--results", "results", "--out", out]
if len(sys.argv) > 2:
    argv += ["--duration", sys.argv[2]]
if len(sys.argv) > 3:
    argv += ["--only", sys.argv[3], "--participants", "WBDS01"]
sys.exit(main(argv))
