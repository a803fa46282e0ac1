"""casadi and OpenSim in one script: simulate, export for OpenSim, then let OpenSim load the
model and run inverse dynamics (neuromech.opensim_tools runs OpenSim in its own process).

    python examples/opensim_in_one_script.py [OUT_DIR] [SECONDS]
"""

import sys

import casadi  # noqa: F401  (imported on purpose: OpenSim's libcasadi would clash with it in-process)

import neuromech as nm
from neuromech.inputs import committed_walker
from neuromech.opensim_export import export_result
from neuromech.opensim_tools import inverse_dynamics, model_info

out = sys.argv[1] if len(sys.argv) > 1 else "out/opensim"
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
part = nm.load_participant("WBDS01")
res = nm.run(nm.load_params(committed_walker("WBDS01"), part), seconds)
paths = export_result(res, out)
info = model_info(paths["model"])
print(f"OpenSim model: {info['mass_kg']:.2f} kg, coordinates {', '.join(info['coordinates'])}")
print(f"inverse dynamics: {inverse_dynamics(paths['id_setup'])}")
