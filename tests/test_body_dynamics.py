"""Physics checks of the 9-DoF body equations of motion (eom/derive.py, eom/functions.py).

1. energy conservation of the conservative body (gravity only) over 2 s of accurate
   integration (RK4 in CasADi's mapaccum on the compiled forward dynamics);
2. left/right mirror symmetry;
3. analytic limit: a thigh swinging as a pendulum about a held hip (massless shank/foot);
4. Newton's second law for the whole body: COM acceleration = g + sum(fext) / m;
5. compiled C, CasADi VM and NumPy-lambdified SymPy give the same numbers.

The comparison against an independent engine (OpenSim/Simbody) is in
tests/test_opensim_oracle.py.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from _body_helpers import acceleration_function, col, perturbed_params, random_inputs, random_state, rel_err

from eom.body import load_body
from eom.compile import find_compiler
from eom.derive import N_FEXT, N_Q, N_TAU, derive_body
from eom.functions import body_functions
from eom.params import BODY_PARAM_NAMES, as_dict, nominal_body_params

IDX = {n: i for i, n in enumerate(BODY_PARAM_NAMES)}


@pytest.fixture(scope="module")
def body():
    """Compiled body functions (CasADi VM with a warning when no C compiler is found)."""
    return load_body()


@pytest.fixture(scope="module")
def body_c():
    if find_compiler() is None:
        pytest.skip("no C compiler (gcc/cc/$CC): cannot test the compiled-C backend")
    return load_body(backend="c")


# --------------------------------------------------------------------------------------
# 1. energy conservation
# --------------------------------------------------------------------------------------

def _rk4_trajectory(fd: ca.Function, p: np.ndarray, t_end: float, n_steps: int) -> ca.Function:
    """``x0 (18x1) -> X (18 x n_steps)``: states after each RK4 step of the unforced body,
    looped inside CasADi (mapaccum), each step calling the compiled forward dynamics."""
    dt = t_end / n_steps
    x = ca.MX.sym("x", 2 * N_Q)
    z_tau, z_f, pp = ca.DM.zeros(N_TAU), ca.DM.zeros(N_FEXT), ca.DM(p)

    def rhs(s):
        return ca.vertcat(s[N_Q:], fd(s[:N_Q], s[N_Q:], z_tau, z_f, pp))

    k1 = rhs(x)
    k2 = rhs(x + dt / 2 * k1)
    k3 = rhs(x + dt / 2 * k2)
    k4 = rhs(x + dt * k3)
    step = ca.Function("rk4_step", [x], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step.mapaccum("rk4_traj", n_steps)


@pytest.mark.parametrize("which", ["nominal", "perturbed"])
def test_energy_conserved_without_torques_and_contact(body, which):
    rng = np.random.default_rng(11 if which == "nominal" else 12)
    p = nominal_body_params() if which == "nominal" else perturbed_params(rng)
    t_end, n_steps = 2.0, 4000          # dt = 0.5 ms
    traj = _rk4_trajectory(body["forward_dynamics"], p, t_end, n_steps)
    energy = body["energy"].map(n_steps + 1)
    p_wrong = p.copy()
    p_wrong[IDX["i_thigh"]] *= 1.01     # sensitivity check: 1 % wrong thigh inertia
    worst = 0.0
    for _ in range(4):
        q0, qd0 = random_state(rng)
        x0 = np.r_[q0, qd0]
        X = np.hstack([x0[:, None], np.asarray(traj(x0))])
        assert np.all(np.isfinite(X))
        # the body is in free fall: the hip must have dropped by ~ g t^2 / 2 (COM exactly)
        assert X[1, -1] < q0[1] - 0.4 * p[IDX["g"]] * t_end**2 / 2
        ke, pe = (col(v) for v in energy(X[:N_Q], X[N_Q:], p))
        E = ke + pe
        # Normalisation: potential energy is relative to y = 0, so E(0) alone could be
        # close to zero; divide by max(|E(0)|, KE(0)) -- the initial total energy and the
        # initial kinetic energy (not the free-fall KE, which grows to ~15 kJ).
        scale = max(abs(E[0]), ke[0])
        drift = np.max(np.abs(E - E[0])) / scale
        worst = max(worst, drift)
        assert drift < 1e-8, f"energy drift {drift:.3e} (E0 = {E[0]:.3f} J)"
        # the same trajectory is far from conserving a wrongly computed energy
        ke_w, pe_w = (col(v) for v in energy(X[:N_Q], X[N_Q:], p_wrong))
        E_w = ke_w + pe_w
        assert np.max(np.abs(E_w - E_w[0])) / scale > 1e3 * max(drift, 1e-12)
    print(f"max relative energy drift ({which}): {worst:.3e}")


# --------------------------------------------------------------------------------------
# 2. mirror symmetry
# --------------------------------------------------------------------------------------

def _swap(v: np.ndarray, a: slice, b: slice) -> np.ndarray:
    w = v.copy()
    w[a], w[b] = v[b], v[a]
    return w


def test_left_right_mirror_symmetry(body):
    rng = np.random.default_rng(3)
    fd = body["forward_dynamics"]
    sq = (slice(3, 6), slice(6, 9))
    st = (slice(0, 3), slice(3, 6))
    sf = (slice(0, 4), slice(4, 8))
    worst = 0.0
    for k in range(8):
        p = nominal_body_params() if k % 2 == 0 else perturbed_params(rng)
        q, qd = random_state(rng)
        tau, fext = random_inputs(rng)
        qdd = col(fd(q, qd, tau, fext, p))
        qdd_m = col(fd(_swap(q, *sq), _swap(qd, *sq), _swap(tau, *st), _swap(fext, *sf), p))
        err = rel_err(qdd_m, _swap(qdd, *sq))
        worst = max(worst, err)
        assert err < 1e-12, err
        # and the mirrored motion really differs (the test is not vacuous)
        assert rel_err(qdd_m, qdd) > 1e-3
    print(f"mirror symmetry max rel err: {worst:.3e}")


# --------------------------------------------------------------------------------------
# 3. analytic limit: thigh pendulum about a held hip
# --------------------------------------------------------------------------------------

def test_thigh_pendulum_limit(body):
    """Massless, inertia-free shanks and feet; x, y, pitch held (zero velocity and
    acceleration).  The right thigh swings freely about the hip:
    (I + m c^2) th'' = -m g c sin th, th = hip_r - pitch its angle from the downward
    vertical; inverse dynamics must give zero hip torque for that th'' and (I + m c^2) d
    for th'' + d; the held left thigh needs m g c sin th_l; massless knees/ankles need no
    torque whatever they do; the base residual is the force/moment holding the body."""
    rng = np.random.default_rng(5)
    inv = body["inverse_dynamics"]
    for k in range(6):
        p = nominal_body_params() if k < 3 else perturbed_params(rng)
        for name in ("m_shank", "i_shank", "m_foot", "i_foot"):
            p[IDX[name]] = 0.0
        P = as_dict(p)
        m, I, c, g = P["m_thigh"], P["i_thigh"], P["c_thigh"], P["g"]
        q, qd = random_state(rng)
        qd[[0, 1, 2, 6]] = 0.0                      # base and left hip at rest
        qdd = rng.uniform(-20.0, 20.0, N_Q)         # knees/ankles: anything (massless)
        qdd[[0, 1, 2, 6]] = 0.0
        th, thd = q[3] - q[2], qd[3]
        th_l = q[6] - q[2]
        qdd[3] = -m * g * c * np.sin(th) / (I + m * c**2)
        tau, res = (col(v) for v in inv(q, qd, qdd, np.zeros(N_FEXT), p))
        tsc = m * g * c                             # torque scale
        assert abs(tau[0]) < 1e-12 * tsc, tau[0]
        assert abs(tau[3] - m * g * c * np.sin(th_l)) < 1e-12 * tsc
        assert np.all(np.abs(tau[[1, 2, 4, 5]]) < 1e-12 * tsc), tau
        # base residual: sum of m a (+ weight); pitch: minus the hip torques + HAT weight
        ax = c * (np.cos(th) * qdd[3] - np.sin(th) * thd**2)
        ay = c * (np.sin(th) * qdd[3] + np.cos(th) * thd**2)
        m_tot = P["m_hat"] + 2 * m
        expect = [m * ax, m_tot * g + m * ay,
                  -P["m_hat"] * g * P["c_hat"] * np.sin(q[2]) - tau[0] - tau[3]]
        assert rel_err(res, expect) < 1e-12, (res, expect)
        # a wrong acceleration needs exactly the missing torque
        d = 1.7
        qdd_w = qdd.copy()
        qdd_w[3] += d
        tau_w = col(inv(q, qd, qdd_w, np.zeros(N_FEXT), p)[0])
        assert abs(tau_w[0] - (I + m * c**2) * d) < 1e-12 * tsc
        assert abs(tau_w[0]) > 0.1


# --------------------------------------------------------------------------------------
# 4. Newton's second law for the whole body
# --------------------------------------------------------------------------------------

def test_whole_body_com_obeys_newton(body):
    """m_tot a_com = sum of contact forces + m_tot g, whatever the joint torques."""
    rng = np.random.default_rng(8)
    acc = acceleration_function()
    worst = 0.0
    for k in range(6):
        p = nominal_body_params() if k % 2 == 0 else perturbed_params(rng)
        P = as_dict(p)
        m_tot = P["m_hat"] + 2 * (P["m_thigh"] + P["m_shank"] + P["m_foot"])
        q, qd = random_state(rng)
        tau, fext = random_inputs(rng)
        qdd = col(body["forward_dynamics"](q, qd, tau, fext, p))
        a_com = col(acc(q, qd, qdd, p)[2])
        expect = np.array([fext[0::2].sum(), fext[1::2].sum()]) / m_tot + [0.0, -P["g"]]
        err = np.max(np.abs(a_com - expect)) / max(np.max(np.abs(expect)), P["g"])
        worst = max(worst, err)
        assert err < 1e-10, (a_com, expect)
    print(f"COM Newton max rel err: {worst:.3e}")


# --------------------------------------------------------------------------------------
# 5. backends agree: compiled C, CasADi VM, NumPy-lambdified SymPy
# --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def numpy_body():
    s = derive_body()
    args = [*s.q, *s.u, *s.tau, *s.fext, *s.p]
    fM = sp.lambdify(args, s.mass_matrix, "numpy", cse=True)
    fF = sp.lambdify(args, s.forcing, "numpy", cse=True)
    fE = sp.lambdify(args, [s.kinetic_energy, s.potential_energy], "numpy", cse=True)

    def fd(q, qd, tau, fext, p):
        a = [*q, *qd, *tau, *fext, *p]
        return np.linalg.solve(np.asarray(fM(*a), float), np.asarray(fF(*a), float).ravel())

    def energy(q, qd, p):
        return np.asarray(fE(*q, *qd, *np.zeros(N_TAU), *np.zeros(N_FEXT), *p), float)

    return fd, energy


def test_backends_agree(body_c, numpy_body):
    vm = body_functions()
    np_fd, np_energy = numpy_body
    rng = np.random.default_rng(21)
    worst = {"fd_c_np": 0.0, "fd_vm_np": 0.0, "fd_c_vm": 0.0, "e_c_np": 0.0, "e_vm_np": 0.0}
    for k in range(10):
        p = nominal_body_params() if k < 3 else perturbed_params(rng)
        q, qd = random_state(rng)
        tau, fext = random_inputs(rng)
        a_np = np_fd(q, qd, tau, fext, p)
        a_c = col(body_c["forward_dynamics"](q, qd, tau, fext, p))
        a_vm = col(vm["forward_dynamics"](q, qd, tau, fext, p))
        e_np = np_energy(q, qd, p)
        e_c = np.array([float(v) for v in body_c["energy"](q, qd, p)])
        e_vm = np.array([float(v) for v in vm["energy"](q, qd, p)])
        for key, err in (("fd_c_np", rel_err(a_c, a_np)), ("fd_vm_np", rel_err(a_vm, a_np)),
                         ("fd_c_vm", rel_err(a_c, a_vm)), ("e_c_np", rel_err(e_c, e_np)),
                         ("e_vm_np", rel_err(e_vm, e_np))):
            worst[key] = max(worst[key], err)
            assert err < 1e-10, (key, err)
    print("backend max rel errs: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))


def test_numpy_body_returns_numpy_equal_to_the_casadi_functions(body):
    """eom.body.numpy_body: the same functions, NumPy in and out (floats for 1 x 1 outputs,
    named tuples for several outputs); its docstring's example runs as written."""
    import eom.body

    nb = eom.body.numpy_body()
    assert set(nb) == set(body)
    rng = np.random.default_rng(5)
    q, qd = random_state(rng)
    tau, fext = random_inputs(rng)
    p = nominal_body_params()
    args = {"mass_forcing": (q, qd, tau, fext, p), "forward_dynamics": (q, qd, tau, fext, p),
            "inverse_dynamics": (q, qd, rng.normal(size=9), fext, p)}
    for name, fn in body.items():
        a = args.get(name, (q, qd, p))
        ours = nb[name](*a)
        ref = fn(*a)
        ref = ref if isinstance(ref, tuple) else (ref,)
        ours_t = ours if isinstance(ours, tuple) else (ours,)
        assert len(ours_t) == len(ref), name
        if len(ref) > 1:
            assert ours._fields == tuple(fn.name_out()), name
        for o, r in zip(ours_t, ref):
            r = np.array(r)
            if r.shape == (1, 1):
                assert isinstance(o, float) and o == r[0, 0], name
            else:
                assert isinstance(o, np.ndarray) and o.shape == (r.shape if r.shape[1] > 1 else (r.shape[0],))
                np.testing.assert_array_equal(o, r.reshape(o.shape))
    with pytest.raises(TypeError, match="forward_dynamics"):
        nb["forward_dynamics"](q, qd, p)
    example = eom.body.__doc__.split("::", 1)[1].split("\n\n:func:", 1)[0]
    env: dict = {}
    exec(compile("\n".join(line[4:] for line in example.splitlines()), "eom/body.py", "exec"), env)
    assert env["qdd"].shape == (9,) and env["qdd"][1] == pytest.approx(-9.81) and env["e"].kinetic == 0.0
