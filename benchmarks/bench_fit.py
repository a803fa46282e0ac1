"""How long ``python -m optim.fit`` takes to find a walker for bodies across the range it is made
for (height 1.50-1.95 m, mass 45-110 kg): the default scenario's first stage (CMA-ES from the
closest shipped walker, scaled; every trial of its cost -- initial speeds 1.25 and 1.4 m/s, the
half step, a 40-s walk -- completed in 1.2-1.35 m/s), stopped at the first walker or after
``--minutes``; prints, per body, the evaluations and minutes to the first walker and the final
check of it (20 s as ``neuromech.simulate`` runs it, 20 s at dt = 0.25 ms, 40 s).

    python benchmarks/bench_fit.py                        # three bodies, 2 workers, 10 minutes each at most
    python benchmarks/bench_fit.py --workers 1 --minutes 5 --out runs/bench_fit
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

#: (name, sex, height m, mass kg): small, middle and large, none of them a shipped participant
BODIES = (("small_female", "female", 1.52, 47.0), ("middle_male", "male", 1.80, 88.0),
          ("large_male", "male", 1.93, 108.0))


def participant_toml(name: str, sex: str, height: float, mass: float) -> str:
    return (f'[participant]\nname = "{name}"\nsex = "{sex}"\nbody_mass_kg = {mass}\nheight_m = {height}\n'
            f'table = "deleva_{sex}"\n')


def main(argv: list[str] | None = None) -> int:
    from optim.fit import fit
    from optim.scenario import default_scenario
    from optim.search import BackendConfig
    from optim.stopping import Budget

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--minutes", type=float, default=10.0, help="at most this long per body")
    ap.add_argument("--bodies", default=",".join(b[0] for b in BODIES))
    ap.add_argument("--out", default=None, help="keep the fits here (default: a temporary folder)")
    args = ap.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="bench_fit_"))
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, sex, height, mass in (b for b in BODIES if b[0] in args.bodies.split(",")):
        toml = out / f"{name}.toml"
        toml.write_text(participant_toml(name, sex, height, mass))
        sc = default_scenario(str(toml))
        walk = replace(sc.stages[0], budget=Budget(stall_generations=None, generations=None, walkers=1,
                                                   time_s=60.0 * args.minutes))
        sc = replace(sc, stages=(walk,), backends=BackendConfig(backend="processes", workers=args.workers))
        t0 = time.perf_counter()
        with open(out / f"{name}.log", "w") as log:
            info = fit(sc, out / name, log=log)
        wall = time.perf_counter() - t0
        fw = info["first_walker"]
        check = info["check"] or {}
        rows.append((name, f"{height:.2f} m {mass:.0f} kg", info["start"].split(" ")[0],
                     "-" if fw is None else str(fw["evaluations"]),
                     "-" if fw is None else f"{fw['elapsed_s'] / 60:.1f}", f"{wall / 60:.1f}",
                     " ".join(f"{k}:{v['status'][:4]}@{v['speed'] or 0:.2f}" for k, v in check.items()
                              if isinstance(v, dict)) or "-"))
        print(" | ".join(rows[-1]), flush=True)
    print(f"\nworkers {args.workers}, os.cpu_count() {os.cpu_count()}, at most {args.minutes:g} min per body; "
          f"fits in {out}")
    print("body | size | start | evaluations to the first walker | minutes to it | minutes in all | final check")
    for r in rows:
        print(" | ".join(r))
    return 0 if all(r[3] != "-" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
