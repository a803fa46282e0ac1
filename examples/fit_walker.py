"""Fit a walker to a body of your own with python -m optim.fit (resumable: run it again after
a stop).  The full fit takes minutes to tens of minutes; a small budget (the second argument,
evaluations of the first stage) shows the files it writes.

    python examples/fit_walker.py [OUT_DIR] [EVALUATIONS]
"""

import sys
from pathlib import Path

from optim.fit import main

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/me")
evaluations = int(sys.argv[2]) if len(sys.argv) > 2 else 0
out.mkdir(parents=True, exist_ok=True)
(out / "me.toml").write_text('[participant]\nname = "me"\nsex = "female"\nbody_mass_kg = 62.0\n'
                             'height_m = 1.65\ntable = "deleva_female"\n')
argv = ["--participant", str(out / "me.toml"), "--out", str(out / "fit")]
if evaluations:  # a one-stage scenario with a small budget
    (out / "quick.toml").write_text(f'participant = "me.toml"\n[[stage]]\nname = "walk"\nalgorithm = "cma"\n'
                                    f'objectives = ["eq12"]\nduration = 2.0\npop_size = 4\n'
                                    f'[stage.budget]\nevaluations = {evaluations}\n')
    argv = ["--scenario", str(out / "quick.toml"), "--out", str(out / "fit"), "--workers", "1"]
sys.exit(main(argv))
