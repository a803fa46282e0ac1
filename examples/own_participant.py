"""A participant of your own: describe the body in a TOML file, start from the shipped walker
of the closest body scaled to yours, and simulate it.  A start, not a fitted walker: it may
fall; python -m optim.fit finds one that walks (examples/fit_walker.py).

    python examples/own_participant.py [OUT_DIR] [SECONDS]
"""

import json
import sys
from pathlib import Path

import neuromech as nm
from neuromech.paramfile import with_body
from optim.walkers import closest_walker, scale_values

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/me")
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
out.mkdir(parents=True, exist_ok=True)
(out / "me.toml").write_text("""[participant]
name = "me"
sex = "female"          # "male" | "female"
body_mass_kg = 62.0
height_m = 1.65
table = "deleva_female" # segment tables: "dempster", "deleva_male", "deleva_female"
""")
me = nm.load_participant(out / "me.toml")
mine = nm.load_params(None, me)                          # nominal values on my body
walker = closest_walker(mine)
start = scale_values(walker.values, nm.load_params(None, nm.load_participant(walker.body)
                                                   if walker.body != "nominal" else None), mine)
(out / "start.json").write_text(json.dumps(with_body(start, me), indent=1))
res = nm.run(nm.load_params(out / "start.json", me), seconds)
print(f"from {walker.source} scaled to my body: {res.status} after {res.t_end:.2f} s")
