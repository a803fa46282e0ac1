"""Your own reference data: write per-cycle means and SDs in the documented CSV format
(docs/reference-data.md; here Winter's data) and measure R of a walk against them.

    python examples/own_reference.py [OUT_DIR] [SECONDS]

The command line: python -m neuromech.simulate --participant WBDS01 --reference my.csv --out DIR
"""

import sys
from pathlib import Path

from neuromech.reference_data import load_reference, write_reference_csv
from neuromech.simulate import main

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/reference")
seconds = sys.argv[2] if len(sys.argv) > 2 else "20"
out.mkdir(parents=True, exist_ok=True)
w = load_reference("winter1991")
mine = write_reference_csv(out / "my.csv", w.gait_cycle_pct, dict(w.mean), dict(w.sd))
sys.exit(main(["--participant", "WBDS01", "--reference", str(mine), "--duration", seconds, "--out", str(out / "run")]))
