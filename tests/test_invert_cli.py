"""`python -m diffterra.invert`: the default run, options, files, and bad input."""

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import inverse as inv
from diffterra import invert
from inverse.synthetic import default_truth, synthetic_dataset

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONTRACT_KEYS = {"params", "stderr", "correlation", "cost", "converged", "warnings"}


def test_default_run_end_to_end(tmp_path):
    """No data arguments: the embedded SPH dataset, as a user runs it (subprocess, --json,
    --out): converged, the observed column of residuals.csv is the CSV's, and the joint fit
    explains the data (RMS drawbar-pull residual below the spread of the observed values)."""
    res = subprocess.run([sys.executable, "-m", "diffterra.invert", "--json", "--out",
                          str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)  # stdout is the JSON and nothing else
    assert CONTRACT_KEYS <= out.keys() and out["converged"]
    assert "truth" not in out and "SPH virtual tests" in out["dataset"]
    assert out["params"]["b1"] == 0.0 and out["linear"]["params"]["b1"] == 0.0
    # every free parameter gets a value and a standard error (n driven to its bound 0 by the
    # plateauing plates is still determined there: a warning says so, no NaN)
    for p in out["free"]:
        assert math.isfinite(out["params"][p]) and math.isfinite(out["stderr"][p]), p
    if out["params"]["n"] < 1e-4:
        assert any(w.startswith("n sits on the edge") for w in out["warnings"]), out["warnings"]
    assert sorted(os.listdir(tmp_path)) == ["fit.png", "residuals.csv", "results.json"]
    assert json.loads((tmp_path / "results.json").read_text()) == out
    with open(tmp_path / "residuals.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    data = inv.read_observations(os.path.join(ROOT, "diffterra", "data",
                                              "default_observations.csv"))
    observed = np.array([float(r["drawbar_pull_N_observed"]) for r in rows])
    np.testing.assert_allclose(observed, data.drawbar_pull, rtol=1e-6)   # CSV: 8 digits
    fitted = np.array([float(r["drawbar_pull_N_fitted"]) for r in rows])
    assert np.sqrt(np.mean((observed - fitted) ** 2)) < observed.std()
    assert (tmp_path / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_synthetic_dataset_recovers_its_truth():
    """The known-truth synthetic dataset through the CLI (--data, --plates, --init its start):
    every free parameter within 4.5 standard errors of the truth (1 % noise). Slow: one more
    CLI compile; the default suite recovers the truth in-process (tests/test_inverse.py)."""
    from inverse.synthetic import default_start

    data = os.path.join(ROOT, "diffterra", "data")
    res = subprocess.run([sys.executable, "-m", "diffterra.invert", "--json",
                          "--data", os.path.join(data, "synthetic_observations.csv"),
                          "--plates", os.path.join(data, "synthetic_plates.csv"),
                          "--init", json.dumps(default_start())],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    assert out["converged"]
    truth = default_truth()
    for p in ("a0", "a1", "b0", "kc", "kphi", "n"):
        assert abs(out["params"][p] - truth[p]) < 4.5 * out["stderr"][p], p


def test_embedded_dataset_is_reproducible(tmp_path):
    from inverse.synthetic import write_default_dataset

    write_default_dataset(tmp_path)
    data = os.path.join(ROOT, "diffterra", "data")
    for name in ("synthetic_observations.csv", "synthetic_plates.csv", "synthetic_dataset.json"):
        assert (tmp_path / name).read_text() == open(os.path.join(data, name)).read(), name


def _write(path, text):
    path.write_text(text)
    return str(path)


def test_user_data_table_and_options(tmp_path, capsys):
    """A user's CSV without wheel columns, the wheel from flags, angles only + plates."""
    obs, plates = synthetic_dataset(quantities=("theta_f", "theta_m", "theta_r"))
    path = tmp_path / "obs.csv"
    inv.write_observations(path, obs)
    text = path.read_text().splitlines()
    # drop the wheel columns: they come from --wheel-radius / --wheel-width
    rows = [line.split(",")[:8] for line in text]
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    inv.write_plates(tmp_path / "plates.csv", plates)
    rc = invert.main(["--data", str(path), "--plates", str(tmp_path / "plates.csv"),
                      "--wheel-radius", "0.4154", "--wheel-width", "0.285",
                      "--free", "a0,a1,b0", "--init", "clay-w20", "--method", "joint",
                      "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["converged"]
    truth = default_truth()
    for p in ("a0", "a1", "b0"):
        assert out["params"][p] == pytest.approx(truth[p], rel=1e-6)
    assert out["free"] == ["a0", "a1", "b0"] and "linear" not in out
    # the readable table: a header row and one row per parameter
    rc = invert.main(["--data", str(path), "--wheel-radius", "0.4154", "--wheel-width",
                      "0.285", "--method", "linear"])
    text = capsys.readouterr().out
    assert rc == 0 and "linear fit" in text and "R² of θm/θf" in text
    a0_row = next(line for line in text.splitlines() if line.startswith("a0 "))
    assert float(a0_row.split()[-1]) == pytest.approx(truth["a0"], rel=1e-6)


def test_scales_reach_the_fit(capsys):
    """`--scales` (keyed by column, in the column's units): doubling every default scale (2 %,
    1°) leaves the fitted parameters and their (rescaled) standard errors and quarters the
    reduced χ²; a tight pull scale alone moves the fit; the scales used are in the JSON.
    Synthetic data with 1 % noise."""
    data = os.path.join(ROOT, "diffterra", "data")
    base = ["--data", os.path.join(data, "synthetic_observations.csv"), "--plates",
            os.path.join(data, "synthetic_plates.csv"), "--method", "joint", "--json"]

    def run(*extra):
        assert invert.main([*base, *extra]) == 0
        return json.loads(capsys.readouterr().out)

    one = run()
    double = {"sinkage_m": "2%", "drawbar_pull_N": "2%", "torque_Nm": "2%",
              "theta_f_deg": 1.0, "theta_m_deg": 1.0, "theta_r_deg": 1.0, "pressure_Pa": "2%"}
    two = run("--scales", json.dumps(double))
    assert one["scales"]["theta_m_deg"] == pytest.approx(0.5) and two["scales"] == double
    assert two["reduced_chi2"] == pytest.approx(one["reduced_chi2"] / 4.0, rel=1e-6)
    for p in ("a0", "a1", "b0", "kc", "kphi", "n"):
        assert two["params"][p] == pytest.approx(one["params"][p], rel=1e-6, abs=1e-9), p
        assert two["stderr"][p] == pytest.approx(one["stderr"][p], rel=1e-4), p
    tight = run("--scales", '{"drawbar_pull_N": 0.01}')
    assert max(abs(tight["params"][p] - one["params"][p]) / one["stderr"][p]
               for p in ("a0", "a1", "b0", "kc", "kphi", "n")) > 0.1


@pytest.mark.parametrize("scales, message", [
    ('{"drawbar_pull": 15}', "unknown scale 'drawbar_pull'"),
    ('{"torque_Nm": 0}', "must be a positive number"),
    ('{"theta_m_deg": "1 deg"}', "or a percentage"),
    ("[1, 2]", "expected a JSON object"),
    ("nofile.json", "neither JSON nor an existing file"),
])
def test_bad_scales_one_line_exit_2(scales, message, capsys):
    rc = invert.main(["--scales", scales, "--method", "joint", "--json"])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1, err


BAD = {
    "missing column": ("load,slip,drawbar_pull_N\n5000,0.1,700\n", "line 1, column 'load_N'"),
    "non-numeric": ("load_N,slip,drawbar_pull_N\n5000,0.1,700\n5000,abc,800\n",
                    "line 3, column 'slip': not a number: 'abc'"),
    "slip range": ("load_N,slip,drawbar_pull_N\n5000,1.2,700\n",
                   "line 2, column 'slip': slip must lie in (-1, 1]"),
    "negative load": ("load_N,slip,drawbar_pull_N\n5000,0.1,700\n-5000,0.2,700\n",
                      "line 3, column 'load_N': load must be positive"),
    "too few": ("load_N,slip,drawbar_pull_N\n5000,0.2,700\n",
                "1 observed values cannot determine 6 free parameters"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_one_line_exit_2_no_files(case, tmp_path, capsys):
    text, message = BAD[case]
    path = _write(tmp_path / "obs.csv", text)
    out_dir = tmp_path / "out"
    rc = invert.main(["--data", path, "--wheel-radius", "0.4", "--wheel-width", "0.3",
                      "--out", str(out_dir)])
    captured = capsys.readouterr()
    assert rc == 2 and captured.out == ""
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and path in err and message in err, err
    assert not out_dir.exists()


def test_unreadable_file_and_bad_init_subprocess(tmp_path):
    """As a user sees it: one line on stderr, exit 2, no traceback."""
    for args, message in (
            (["--data", str(tmp_path / "nope.csv")], "nope.csv: cannot read file"),
            (["--init", '{"kq": 1}'], "--init: unknown parameter 'kq'"),
            (["--plates", _write(tmp_path / "p.csv", "plate_width_m,sinkage_m,pressure_Pa\n"
                                 "0.05,0.01,-3\n")], "line 2, column 'pressure_Pa'")):
        res = subprocess.run([sys.executable, "-m", "diffterra.invert", *args], cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 2, res.stderr
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert message in res.stderr and res.stdout == ""


def test_help_states_units():
    text = invert._parser().format_help()
    for unit in ("load_N [N]", "theta_f_deg", "degrees", "plate_width_m [m]", "pressure_Pa [Pa]",
                 "N/m^(n+1)"):
        assert unit in text


def test_csv_round_trip(tmp_path):
    obs, plates = synthetic_dataset()
    obs = obs.subset(np.arange(len(obs)) != 3)
    inv.write_observations(tmp_path / "o.csv", obs)
    back = inv.read_observations(tmp_path / "o.csv")
    for q in inv.QUANTITIES + ("load", "slip", "wheel_radius", "wheel_width"):
        np.testing.assert_allclose(getattr(back, q), getattr(obs, q), rtol=1e-9)
