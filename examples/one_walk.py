"""One walk from Python: participant WBDS01 with its committed walker, summarised and written.

    python examples/one_walk.py [OUT_DIR] [SECONDS]

The command line does the same: python -m neuromech.simulate --participant WBDS01 --out out/WBDS01 --plot
"""

import sys

import neuromech as nm

out = sys.argv[1] if len(sys.argv) > 1 else "out/WBDS01"
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
part = nm.load_participant("WBDS01")                     # a shipped number/name, or a TOML file
p = nm.load_params(nm.committed_walker("WBDS01"), part)  # its committed walker on its body
res = nm.run(p, seconds)                                 # a SimResult: status, cause, t_end, records
print(res)
summary = nm.write_outputs(res, out, part, plot=True)    # timeseries.csv, summary.json, run.png
print(nm.summary_text(summary))                           # what python -m neuromech.simulate prints
print(f"wrote {out}")
