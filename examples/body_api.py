"""The body alone: forward dynamics and energy of the compiled 9-DoF body at a pose, as NumPy
arrays (eom.body.numpy_body; eom.body.load_body gives the CasADi functions themselves).

    python examples/body_api.py
"""

import numpy as np

from eom.body import numpy_body
from eom.params import nominal_body_params

body = numpy_body()                    # compiled C, cached; CasADi VM with a warning if no compiler
p = nominal_body_params()              # the 80 kg nominal body (eom.participant: any other)
q = np.zeros(9)                        # x, y, pitch, hip/knee/ankle right, left (m, rad): upright
q[1] = 0.9                             # hip 0.9 m above the floor
qd = np.zeros(9)                       # velocities (m/s, rad/s)
tau = np.zeros(6)                      # joint torques (N m)
fext = np.zeros(8)                     # heel and ball forces, x and y, right then left (N)
qdd = body["forward_dynamics"](q, qd, tau, fext, p)     # a (9,) array
e = body["energy"](q, qd, p)                            # a named tuple of floats
print("accelerations:", np.round(qdd, 3))
print(f"energy: kinetic {e.kinetic:.1f} J, potential {e.potential:.1f} J")
