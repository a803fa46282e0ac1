"""Long runs in bounded memory: the time series streamed to disk chunk by chunk (the same file
as written from a whole result), a summary-only mode, at most KEEP_SAMPLES samples in memory
(the summary of a longer run says which part it covers); 3600 s stay under 500 MB."""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import neuromech as nm
from neuromech.inputs import load_body, load_params
from neuromech.recording import Records
from neuromech.simulate import main
from neuromech.writers import simulate_to_folder, write_timeseries

ROOT = Path(__file__).resolve().parents[1]


def _wbds01() -> np.ndarray:
    return load_params(ROOT / "results" / "WBDS01" / "optimum.json", load_body("WBDS01"))


def test_records_keep_the_latest_samples_and_pass_every_piece_on() -> None:
    seen = []
    r = Records(keep=5, sink=lambda t, X, Y: seen.append(t.copy()))
    for k in range(4):
        t = np.arange(3.0) + 3 * k
        r.append(t, t[:, None] * np.ones((1, 2)), -t[:, None])
    t, X, Y = r.arrays()
    np.testing.assert_array_equal(t, [7, 8, 9, 10, 11])
    np.testing.assert_array_equal(X[:, 1], t)
    np.testing.assert_array_equal(Y[:, 0], -t)
    np.testing.assert_array_equal(np.concatenate(seen), np.arange(12.0))
    with pytest.raises(ValueError, match="keep"):
        Records(keep=1)


def test_streamed_timeseries_equals_the_whole_result_written_at_once(tmp_path: Path) -> None:
    p = _wbds01()
    res = nm.run(p, 2.0)
    write_timeseries(res, tmp_path / "whole.csv")
    summary = simulate_to_folder(p, 2.0, res.cfg, tmp_path / "streamed", keep=150)
    assert filecmp.cmp(tmp_path / "whole.csv", tmp_path / "streamed" / "timeseries.csv", shallow=False)
    # only the last 150 samples were kept: the summary says so, the distance is the whole run's
    window = summary["summary_window"]
    assert window["samples"] == 150 and window["to_s"] == 2.0 and window["from_s"] == pytest.approx(2.0 - 149 * 0.005)
    assert summary["distance_m"] == pytest.approx(float(res.x("x")[-1] - res.x("x")[0]), abs=1e-12)
    assert summary["status"] == "completed" and summary["time_walked_s"] == 2.0


def test_summary_only_writes_the_same_summary_and_no_timeseries(tmp_path: Path, capsys) -> None:
    args = ["--participant", "WBDS01", "--duration", "3"]
    assert main([*args, "--out", str(tmp_path / "full")]) == 0
    assert main([*args, "--out", str(tmp_path / "short"), "--summary-only"]) == 0
    capsys.readouterr()
    assert not (tmp_path / "short" / "timeseries.csv").exists()
    assert (tmp_path / "full" / "timeseries.csv").is_file()
    full, short = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("full", "short"))
    assert short == full and "summary_window" not in full


def _peak_rss_mb(args: list[str]) -> tuple[int, float, str]:
    """Exit status, peak RSS (MB) and stderr of ``python -m neuromech.simulate args`` in a child
    process, measured by getrusage(RUSAGE_CHILDREN) in a fresh interpreter."""
    code = ("import resource, subprocess, sys\n"
            "r = subprocess.run([sys.executable, '-m', 'neuromech.simulate', *sys.argv[1:]], capture_output=True, "
            "text=True)\n"
            "print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
            "sys.stderr.write(r.stderr)\n")
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, check=True)
    status, kb = out.stdout.split()
    return int(status), int(kb) / 1024.0, out.stderr


@pytest.mark.slow
@pytest.mark.parametrize("every", ["10", "1"])
def test_a_3600_s_walk_stays_under_500_mb(tmp_path: Path, every: str) -> None:
    status, mb, err = _peak_rss_mb(["--participant", "WBDS01", "--duration", "3600", "--record-every", every,
                                    "--summary-only", "--out", str(tmp_path / "long")])
    assert status == 0, err
    assert "Error" not in err
    assert mb < 500.0, f"peak RSS {mb:.0f} MB"
    summary = json.loads((tmp_path / "long" / "summary.json").read_text())
    assert summary["time_walked_s"] == 3600.0 and summary["summary_window"]["to_s"] == 3600.0
