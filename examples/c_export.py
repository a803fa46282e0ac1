"""Export the closed-loop walker as standalone C for a participant and its walker, build the
example driver with the system compiler and run it.

    python examples/c_export.py [OUT_DIR] [SECONDS]

The command line: python -m neuromech.export --out out/c
"""

import subprocess
import sys
from pathlib import Path

from neuromech.export import main

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/c")
seconds = sys.argv[2] if len(sys.argv) > 2 else "20"
if main(["--out", str(out)]) != 0:
    sys.exit(1)
subprocess.run(["gcc", "-O2", "-o", "example", "example_walker.c", "walker.c", "-lm"], cwd=out, check=True)
subprocess.run(["./example", seconds], cwd=out, check=True)
print(f"{out / 'walker.csv'}: {sum(1 for _ in open(out / 'walker.csv')) - 1} rows")
