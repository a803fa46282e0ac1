"""The body alone: forward dynamics of the compiled 9-DoF body at a pose, as NumPy arrays.

    python examples/body_api.py
"""

import numpy as np

from eom.body import load_body
from eom.params import nominal_body_params

body = load_body()                     # compiled C, cached; CasADi VM with a warning if no compiler
q = np.zeros(9)                        # x, y, pitch, hip/knee/ankle right, left (m, rad): upright
q[1] = 0.9                             # hip 0.9 m above the floor
qd = np.zeros(9)                       # velocities (m/s, rad/s)
tau = np.zeros(6)                      # joint torques (N m)
fext = np.zeros(8)                     # heel and ball forces, x and y, right then left (N)
qdd = np.array(body["forward_dynamics"](q, qd, tau, fext, nominal_body_params())).ravel()
print("accelerations:", np.round(qdd, 3))
