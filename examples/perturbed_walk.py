"""Pushes, a step and a slope from Python: participant WBDS01's committed walker perturbed.

    python examples/perturbed_walk.py [OUT_DIR] [SECONDS]

The command line does the same with --push AT,DURATION,FX[,FY], --ground FILE and --slope DEG
(python -m neuromech.simulate --help); conventions in neuromech/environment.py.
"""

import sys

import neuromech as nm

out = sys.argv[1] if len(sys.argv) > 1 else "out/perturbed"
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
part = nm.load_participant("WBDS01")
p = nm.load_params(nm.committed_walker("WBDS01"), part)
pert = nm.Perturbations(
    pushes=(nm.Push(at=0.4 * seconds, duration=0.1, fx=100.0),      # 100 N forward on the trunk for 0.1 s
            nm.Push(at=0.7 * seconds, duration=0.1, fx=-80.0, fy=20.0)),
    ground=nm.Ground.step(at=2.0, height=-0.01),                    # a 1-cm step down 2 m ahead
    slope_deg=1.0)                                                  # 1 degree uphill (tilted gravity)
res = nm.run(p, seconds, perturbations=pert)  # the walker compiled with the environment input
print(res)
nm.write_outputs(res, out, part, plot=True)
print(f"{'recovered' if res.completed else 'fell'}; wrote {out}")
