"""The walker exported as standalone C: builds with gcc and libm only, its driver's CSV
matches the Python simulation."""

import csv
import subprocess

import numpy as np
import pytest

from eom.compile import find_compiler
from neuromech.export import export_walker
from neuromech.params import ALL_PARAMS, nominal_params
from neuromech.runner import simulate
from neuromech.walker import SimConfig, output_layout


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("walker_c")
    export_walker(out)
    subprocess.run([cc, "-O2", "-o", "example", "example_walker.c", "walker.c", "-lm"], cwd=out, check=True)
    subprocess.run(["./example", "1.0"], cwd=out, check=True, capture_output=True)
    return out


def test_exported_driver_csv_matches_python_simulation(exported):
    with open(exported / "walker.csv") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    cfg = SimConfig()
    assert header[0] == "time [s]" and "hip_r [rad]" in header and len(header) == 1 + 18 + output_layout().size
    assert data.shape[0] == round(1.0 / cfg.record_dt) + 1
    res = simulate(nominal_params(), 1.0, cfg)
    n = min(len(res.t), 51)  # first 0.5 s (the walker may fall later; chaos amplifies rounding)
    np.testing.assert_allclose(data[:n, 0], res.t[:n], atol=1e-12)
    np.testing.assert_allclose(data[:n, 1:19], res.X[:n, :18], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(data[:n, 19:], res.Y[:n], rtol=1e-6, atol=1e-6)


def test_exported_header_documents_every_parameter_and_state(exported):
    doc = (exported / "walker_doc.h").read_text()
    for s in ALL_PARAMS:
        assert f" {s.name} " in doc
    for name in ("hip_r (rad)", "act_APF_r", "buf_pitch", "E_met_kr_APF_r"):
        assert name in doc
    assert "WALKER_P_NOMINAL" in doc
    nominal = doc.split("WALKER_P_NOMINAL[WALKER_N_P] = {")[1].split("}")[0]
    values = np.array([float(v) for v in nominal.replace("\n", " ").split(",") if v.strip()])
    np.testing.assert_array_equal(values, nominal_params())
