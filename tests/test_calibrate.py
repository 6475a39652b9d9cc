"""End-to-end virtual calibration (`python -m diffterra.calibrate --quick`): physical
consistency of the SPH observations, fitted parameters inside the Wong–Reece ranges, the joint
fit's held-out error no worse than the linear fit's, outputs readable by the invert CLI."""

import json
import math
import os

import numpy as np
import pytest


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from diffterra import calibrate

    out = tmp_path_factory.mktemp("calibration")
    cache = tmp_path_factory.mktemp("sph-cache")
    plan = calibrate.plan_for("clay-w20", quick=True)
    result = calibrate.calibrate(plan, cache_dir=str(cache), progress=False)
    calibrate.write_outputs(result, str(out))
    return result, out, plan, cache


def _by(rows, load):
    sel = sorted((r for r in rows if r["load_N"] == load), key=lambda r: r["slip"])
    return sel


def test_quick_observations_are_physically_consistent(quick):
    """Sinkage grows with load at every slip and with slip at every load; the torque grows
    with slip; the drawbar pull grows from the lowest to the highest slip; the vertical force
    balances the load within 10 % (coarse dx = 40 mm, short travel)."""
    result, _, plan, _ = quick
    rows = result.wheel
    for slip in plan.slips:
        z = {r["load_N"]: r["sinkage_m"] for r in rows if r["slip"] == slip}
        assert z[7000.0] > z[5000.0], (slip, z)
    for load in plan.loads:
        sel = _by(rows, load)
        assert all(b["sinkage_m"] > a["sinkage_m"] for a, b in zip(sel, sel[1:])), sel
        assert all(b["torque_Nm"] > a["torque_Nm"] for a, b in zip(sel, sel[1:])), sel
        assert sel[-1]["drawbar_pull_N"] > sel[0]["drawbar_pull_N"]
        for r in sel:
            assert abs(r["vertical_force_N"] - load) <= 0.10 * load, r


def test_quick_fits_inside_wong_reece_ranges_and_joint_not_worse(quick):
    """The joint fit's parameters lie in the ranges of `inverse` (paper, after eq. 30) by
    construction of its parameter transform, so what is checked is that a joint fit that
    ends on an edge of them (0 ≤ a0, 0 ≤ a1, a0 + a1 ≤ 1, |b0| < 1, n > 0) says so in its
    warnings. The linear fit's θm/θf line and mean θr/θf come from the SPH angles directly,
    unconstrained: they must land inside (0 < a0 < 1) with the exit behind the vertical
    (b0 < 0). The joint fit's held-out drawbar-pull error is no larger than the linear
    fit's."""
    result, _, _, _ = quick
    for angles, by in result.fits.items():
        p = by["joint"]["params"]
        gaps = {"a0": p["a0"], "a1": p["a1"], "a0 + a1": 1 - p["a0"] - p["a1"],
                "b0": 1 - abs(p["b0"]), "n": p["n"]}
        warned = " ".join(by["joint"]["warnings"])
        for name, gap in gaps.items():
            if gap < 1e-6:
                assert f"{name} sits on the edge" in warned, (angles, name, p, warned)
        lin = by["linear"]["params"]
        assert 0 < lin["a0"] < 1 and -1 < lin["b0"] < 0, (angles, lin)
    s = result.summary
    for angles in result.fits:
        joint, linear = s[f"joint/{angles}"], s[f"linear/{angles}"]
        assert math.isfinite(joint["drawbar_pull_N"])
        # a linear-fit set without a solution at a held-out point counts as worse
        if math.isfinite(linear["drawbar_pull_N"]):
            assert joint["drawbar_pull_N"] <= linear["drawbar_pull_N"], s
        # in-sample: the joint fit minimises the pull residuals, the linear fit never sees them
        fit = result.fit_summary
        assert len(result.fit_errors[f"joint/{angles}"]["drawbar_pull_N"]) == len(
            result.wheel)
        assert fit[f"joint/{angles}"]["drawbar_pull_N"] <= fit[f"linear/{angles}"][
            "drawbar_pull_N"], fit


def test_quick_table3_fit_holds_the_papers_sinkage_law_and_costs_no_less(quick):
    """The joint fit with Table 3's kc, kφ, n held fixed (`calibrate._pipeline.TABLE3`):
    its model carries the paper's kc, kφ, n, it frees only a0, a1, b0, and its least-squares
    cost on the same observations is no lower than the full joint fit's (which frees a
    superset: a lower cost would mean the full fit stopped short of its minimum); its
    held-out errors are reported beside the others."""
    from diffterra import presets
    from diffterra.calibrate._pipeline import TABLE3

    result, _, _, _ = quick
    paper = presets.soil("clay-w20")
    for angles, by in result.fits.items():
        soil, _ = result.models[angles][TABLE3]
        assert (float(soil.kc), float(soil.kphi), float(soil.n)) == pytest.approx(
            (paper.kc, paper.kphi, paper.n), rel=1e-12)
        assert set(by[TABLE3]["params"]) == {"a0", "a1", "b0"}
        assert by["joint"]["cost"] <= by[TABLE3]["cost"] * (1 + 1e-6), (angles, by)
        assert math.isfinite(result.summary[f"{TABLE3}/{angles}"]["drawbar_pull_N"])


def test_quick_outputs_and_cache(quick):
    """report.md, results.json, CSVs that `inverse.read_observations` reads back; a second
    run of the plan loads every SPH run from the cache."""
    import inverse
    from diffterra import calibrate

    result, out, plan, cache = quick
    for name in ("report.md", "results.json", "observations_direct.csv", "plates.csv",
                 "heldout.csv", "traction_slip.png", "angles.png", "errors.png"):
        assert (out / name).exists(), name
    obs = inverse.read_observations(out / "observations_direct.csv")
    np.testing.assert_allclose(obs.sinkage, [r["sinkage_m"] for r in result.wheel],
                               rtol=1e-9)
    res = json.loads((out / "results.json").read_text())
    assert set(res["summary"]) == set(result.summary)
    again = calibrate.calibrate(plan, cache_dir=str(cache), progress=False)
    assert all(r["cached"] for r in again.wheel + again.heldout)
    assert [r["sinkage_m"] for r in again.wheel] == [r["sinkage_m"] for r in result.wheel]


def test_quick_exports_the_invert_default_dataset(quick, tmp_path):
    """`write_default_dataset` (`scripts/export_default_dataset.py`): the wheel grid, plates and
    held-out rows as the invert CLI reads them, and a start holding every model parameter."""
    import inverse
    from diffterra import sph
    from diffterra.calibrate._export import write_default_dataset
    from inverse._params import PARAMETERS

    result, _, _, _ = quick
    write_default_dataset(result, str(tmp_path))
    obs = inverse.read_observations(tmp_path / "default_observations.csv")
    np.testing.assert_allclose(obs.drawbar_pull, [r["drawbar_pull_N"] for r in result.wheel],
                               rtol=1e-9)
    held = inverse.read_observations(tmp_path / "default_heldout.csv")
    assert len(held) == len(result.heldout)
    assert len(inverse.read_plates(tmp_path / "default_plates.csv")) == len(result.plates)
    meta = json.loads((tmp_path / "default_dataset.json").read_text())
    assert set(meta["start"]) == set(PARAMETERS) and "truth" not in meta
    assert meta["solver_version"] == sph.SOLVER_VERSION and "--quick" in meta["command"]
    assert meta["command"].startswith("python scripts/export_default_dataset.py --soil ")


def test_quick_joint_fit_is_scaled_by_the_runs_standard_errors(quick, tmp_path):
    """The joint fit's residual scales are the root mean square of the wheel runs' own
    standard errors (recomputed here from the rows), the exported dataset states them, and
    the reported reduced χ² is relative to them: a fit restarted at the reported parameters
    with those scales ends where it started with the same χ², one with the default scales
    reads a different χ²."""
    import inverse
    from diffterra.calibrate import _pipeline
    from diffterra.calibrate._export import write_default_dataset

    result, _, _, _ = quick
    for col, se in _pipeline.SE_COLUMNS.items():
        v = np.array([r[se] for r in result.wheel], float)
        assert np.all(v > 0) and result.scales[col] == pytest.approx(np.sqrt(np.mean(v**2)))
    write_default_dataset(result, str(tmp_path))
    meta = json.loads((tmp_path / "default_dataset.json").read_text())
    assert meta["scales"] == {**result.scales, "pressure_Pa": "1%"}
    soil, angles = result.models["direct"]["joint"]
    free = list(result.fits["direct"]["joint"]["params"])
    obs, plates = result.observations["direct"], result.plates
    again = inverse.fit(obs, plates, free=free, soil=soil, angles=angles,
                        scales=inverse.scales_from_columns(result.scales))
    chi2 = result.fits["direct"]["joint"]["reduced_chi2"]
    assert again.reduced_chi2 == pytest.approx(chi2, rel=1e-4)
    default = inverse.fit(obs, plates, free=free, soil=soil, angles=angles)
    assert abs(default.reduced_chi2 / chi2 - 1.0) > 0.1


def test_noise_floor_is_the_mean_error_of_the_true_means_against_noisy_runs():
    """`calibrate.noise_floor`: the mean relative error of the true values against runs
    drawn with the stated standard errors (Monte Carlo, 20 000 draws per row) matches the
    formula within 3 %; a doubled standard error doubles it; a row without one gives None."""
    from diffterra.calibrate import _pipeline, noise_floor

    rng = np.random.default_rng(7)
    true = [dict(load_N=6000.0, slip=0.08, drawbar_pull_N=-149.0, torque_Nm=594.0,
                 sinkage_m=0.0423, drawbar_pull_se_N=13.0, torque_se_Nm=2.5,
                 sinkage_se_m=0.0011),
            dict(load_N=5000.0, slip=0.25, drawbar_pull_N=373.0, torque_Nm=661.0,
                 sinkage_m=0.0421, drawbar_pull_se_N=11.0, torque_se_Nm=2.0,
                 sinkage_se_m=0.0006)]
    floor = noise_floor(true)
    draws = 20000
    for q in ("drawbar_pull_N", "torque_Nm", "sinkage_m"):
        se_col = _pipeline.SE_COLUMNS[q]
        errs = []
        for r in true:   # the model at the true mean, the run at the true mean plus noise
            run = r[q] + r[se_col] * rng.standard_normal(draws)
            errs.append(np.mean(np.abs(r[q] - run) / np.abs(run)))
        assert floor[q] == pytest.approx(np.mean(errs), rel=0.03)
    per_load = np.mean([np.mean(np.abs(r["drawbar_pull_se_N"] * rng.standard_normal(draws)))
                        / r["load_N"] for r in true])
    assert floor["drawbar_pull_per_load"] == pytest.approx(per_load, rel=0.03)
    doubled = noise_floor([dict(r, drawbar_pull_se_N=2 * r["drawbar_pull_se_N"])
                           for r in true])
    assert doubled["drawbar_pull_N"] == pytest.approx(2 * floor["drawbar_pull_N"])
    assert noise_floor([{k: v for k, v in true[0].items() if k != "torque_se_Nm"}]) is None


def test_quick_report_states_the_runs_noise_floor(quick):
    """The quick calibration carries the noise floor of its own rows and prints it as the
    last row of the held-out table."""
    from diffterra.calibrate import noise_floor

    result, out, _, _ = quick
    assert result.noise_floor["fit"] == pytest.approx(noise_floor(result.wheel))
    report = (out / "report.md").read_text()
    line = next(ln for ln in report.splitlines() if ln.startswith("| the runs' own noise"))
    cells = [c.strip() for c in line.strip("|").split("|")[1:]]
    assert cells[4] == f"{100 * result.noise_floor['fit']['drawbar_pull_N']:.1f} %"


def test_report_counts_the_rows_a_parameter_set_solves(quick):
    """A held-out or in-sample mean skips the rows where the model has no solution: the
    report says over how many rows of how many each such mean is taken, and the mean is that
    of the solved rows, recomputed here from the per-row errors."""
    import dataclasses

    from diffterra.calibrate._pipeline import _means, solved_rows
    from diffterra.calibrate._report import _report

    result, _, _, _ = quick
    key = next(iter(result.errors))
    n = len(result.errors[key]["drawbar_pull_N"])
    assert n >= 2
    assert solved_rows(result.errors)[key] == (n, n)
    errors = {k: {q: list(v) for q, v in e.items()} for k, e in result.errors.items()}
    for q in errors[key]:
        errors[key][q][0] = math.nan                # the first held-out row: no solution
    lost = dataclasses.replace(result, errors=errors, summary=_means(errors))
    assert solved_rows(lost.errors)[key] == (n - 1, n)
    line = next(ln for ln in _report(lost, []).splitlines() if ln.startswith(f"| {key} |"))
    cells = [c.strip() for c in line.strip("|").split("|")[1:]]
    pull = float(np.mean(result.errors[key]["drawbar_pull_N"][1:]))
    assert cells[0] == f"{100 * pull:.1f} % ({n - 1} of {n})", cells
    assert "of" not in cells[4]                       # the in-sample rows all solved
    assert "(k of n): the mean over the k rows" in _report(lost, [])
    assert "(k of n)" not in _report(result, [])


def test_quick_free_set_reaches_the_fit_report_and_export(quick, tmp_path):
    """`Plan.free` (`--free`): a calibration with K free as well loads every SPH run from the
    cache, fits K (it leaves the paper's Table 3 value it starts from), and says so in the
    report's command and table and in the exported dataset's free list."""
    import dataclasses

    from diffterra import calibrate, presets
    from diffterra.calibrate._export import write_default_dataset

    _, _, plan, cache = quick
    with pytest.raises(ValueError, match="unknown parameter 'kq'"):
        calibrate.calibrate(dataclasses.replace(plan, free="a0,kq"), cache_dir=str(cache),
                            progress=False)
    result = calibrate.calibrate(dataclasses.replace(plan, free="K,a0,a1,b0,kc,kphi,n"),
                                 cache_dir=str(cache), progress=False)
    assert all(r["cached"] for r in result.wheel + result.heldout)
    k_paper = presets.soil("clay-w20").K
    for angles, by in result.fits.items():
        k = by["joint"]["params"]["K"]
        assert math.isfinite(k) and abs(k / k_paper - 1) > 1e-3, (angles, k, k_paper)
    calibrate.write_outputs(result, str(tmp_path / "out"))
    report = (tmp_path / "out" / "report.md").read_text()
    assert "--free a0,a1,b0,kc,kphi,n,K`" in report
    assert "| a0 | a1 | b0 | kc | kphi | n | K | notes |" in report
    write_default_dataset(result, str(tmp_path / "data"))
    meta = json.loads((tmp_path / "data" / "default_dataset.json").read_text())
    assert meta["free"] == ["a0", "a1", "b0", "kc", "kphi", "n", "K"]


def test_wheel_spacing_flag_reaches_the_plan_and_the_report_command(capsys):
    """`--wheel-spacing M`: out-of-range spacings stop with a message before any run; a
    spacing other than the plan's default is written into the report's command line (so the
    report says how to reproduce it), the default one is not."""
    import dataclasses

    from diffterra import calibrate
    from diffterra.calibrate._plan import _command

    with pytest.raises(SystemExit):
        calibrate.main(["--wheel-spacing", "0.5", "--quiet"])
    assert "--wheel-spacing: 0.5 m is outside" in capsys.readouterr().err
    plan = calibrate.plan_for("clay-w15")
    assert "--wheel-spacing" not in _command(dataclasses.asdict(plan))
    fine = dataclasses.asdict(dataclasses.replace(plan, wheel_spacing=0.014))
    assert _command(fine) == "python -m diffterra.calibrate --soil clay-w15 " \
                             "--wheel-spacing 0.014"


def test_calibrate_leaves_jax_configuration_to_the_caller():
    """In a fresh process without float64, `calibrate()` refuses with a message that says what
    to do, and JAX's configuration is as the caller left it."""
    import subprocess
    import sys

    code = ("import jax\nfrom diffterra import calibrate\n"
            "try:\n    calibrate.calibrate(calibrate.plan_for('clay-w20', quick=True))\n"
            "except RuntimeError as err:\n    print('refused:', err)\n"
            "print('x64', jax.config.jax_enable_x64)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "refused: calibrate() computes in float64" in out.stdout
    assert "x64 False" in out.stdout


def test_3d_plan_reaches_the_wheel_runs_and_the_command(capsys):
    """`plan_for(dim=3)` / `--dim 3`: its wheel settings are keywords `sph.wheel_runs` takes
    (a misspelt one would fail after the plates), they ask for 3D in float32, the command
    line says `--dim 3`, and the quick plan refuses 3D before any run."""
    import dataclasses
    import inspect

    from diffterra import calibrate, sph
    from diffterra.calibrate._plan import _command

    plan = calibrate.plan_for("clay-w20", dim=3)
    kw = plan.wheel_settings()
    assert set(kw) <= set(inspect.signature(sph.wheel_runs).parameters)
    assert kw["dim"] == 3 and kw["float32"] is True
    assert "dim" not in calibrate.plan_for("clay-w20").wheel_settings()
    # the 3D plan's runs go on until steady as the 3D defaults do; a changed travel is kept
    assert plan.wheel_travels() == sph.wheel_travels(
        sph.WHEEL_RUN_DEFAULTS[3].travel, sph.WHEEL_RUN_DEFAULTS[3].max_travel,
        sph.WHEEL_RUN_DEFAULTS[3].frames)
    assert kw["max_travel"] == sph.WHEEL_RUN_DEFAULTS[3].max_travel
    # the wheel runs take the 3D default CFL, the plates their own (the plan's `cfl`)
    assert kw["cfl"] == sph.WHEEL_RUN_DEFAULTS[3].cfl == plan.wheel_cfl
    assert dataclasses.replace(plan, cfl=0.1).wheel_settings()["cfl"] == plan.wheel_cfl
    assert "max_travel" not in plan.wheel_settings(travel=1.0)
    assert calibrate.plan_for("clay-w20").wheel_travels() == ((0.8, 80),)
    assert _command(dataclasses.asdict(plan)) == "python -m diffterra.calibrate --soil " \
                                                 "clay-w20 --dim 3"
    with pytest.raises(ValueError, match="quick plan is 2D"):
        calibrate.plan_for("clay-w20", quick=True, dim=3)
    with pytest.raises(SystemExit):
        calibrate.main(["--quick", "--dim", "3", "--quiet"])
    assert "leave out --dim 3" in capsys.readouterr().err


def test_quick_calibration_reruns_from_summaries_without_sph(quick, tmp_path, monkeypatch):
    """`calibrate(plan, summaries=CSV)`: the wheel runs written as a summaries CSV
    (`summary_row`, the format of the committed 3D grid) stand in for the runs — no SPH wheel
    run is made, the rows and the fits come out as from the runs themselves; rows of another
    solver version do not count (the wheel runs are asked for again)."""
    from diffterra import calibrate, sph
    from diffterra.calibrate import _summaries

    result, _, plan, cache = quick
    conditions = [(w, s) for w in plan.loads for s in plan.slips] + list(plan.heldout)
    runs = sph.wheel_runs(plan.soil, conditions, **plan.wheel_settings(), cache_dir=str(cache))
    assert all(r.cached for r in runs)
    path = tmp_path / "summaries.csv"
    _summaries.write_summaries(path, [_summaries.summary_row(r, plan.soil) for r in runs])
    asked = []

    def no_sph(soil, todo, **kw):
        asked.append(list(todo))
        raise AssertionError("an SPH wheel run was asked for")

    monkeypatch.setattr(sph, "wheel_runs", no_sph)
    again = calibrate.calibrate(plan, cache_dir=str(cache), progress=False, summaries=path)
    assert not asked and all(r["from_summaries"] for r in again.wheel + again.heldout)
    for a, b in zip(again.wheel, result.wheel):
        for k in ("sinkage_m", "drawbar_pull_N", "torque_Nm", "theta_f_deg",
                  "image_theta_m_deg", "image_frames"):
            assert a[k] == pytest.approx(b[k], rel=1e-12), k
    for angles, by in result.fits.items():
        for key, value in by["joint"]["params"].items():
            assert again.fits[angles]["joint"]["params"][key] == pytest.approx(value, rel=1e-6)
    assert again.scales == pytest.approx(result.scales, rel=1e-12)   # the *_se_* columns
    from diffterra.calibrate._export import write_default_dataset

    write_default_dataset(again, str(tmp_path / "data"), summaries=[str(path)])
    meta = json.loads((tmp_path / "data" / "default_dataset.json").read_text())
    assert meta["command"].endswith(f" --summaries {os.path.relpath(path)}")
    stale = _summaries.read_summaries(path)
    for row in stale:
        row["solver_version"] = "2000-01-01a"
    _summaries.write_summaries(path, stale)
    with pytest.raises(AssertionError, match="SPH wheel run was asked"):
        calibrate.calibrate(plan, cache_dir=str(cache), progress=False, summaries=path)
    assert len(asked) == 1 and len(asked[0]) == len(plan.loads) * len(plan.slips)


def test_summaries_matching_takes_the_row_a_run_until_steady_returns():
    """Of a condition's rows at the travels a run tries until steady, `matching` takes the one
    the run would return: the shortest steady row, else the row at the longest travel; a
    condition with only unsteady rows short of the longest travel has none (its run goes
    on), and a row at another travel or frame count, or with another setting, never counts."""
    from diffterra.calibrate import _summaries

    travels = ((1.5, 60), (2.0, 80), (2.5, 100))

    def row(load, travel, frames, steady, cfl=0.2):
        return dict(load_N=load, slip=0.2, travel_m=travel, frames=frames, steady=steady,
                    cfl=cfl)

    rows = [row(1, 1.5, 60, True), row(1, 2.0, 80, True),          # steady at once
            row(2, 1.5, 60, False), row(2, 2.0, 80, True),         # steady on the rerun
            row(3, 1.5, 60, False),                                # its rerun not there
            row(4, 2.5, 100, False), row(4, 1.5, 60, False), row(4, 2.0, 80, False),
            row(5, 2.0, 60, True),                                 # frames of no stage
            row(6, 1.5, 60, True, cfl=0.3)]                        # another setting
    found = _summaries.matching(rows, {"travels": travels, "cfl": 0.2})
    assert {k[0]: v["travel_m"] for k, v in found.items()} == {1: 1.5, 2: 2.0, 4: 2.5}
    # one travel (a plan that does not extend): its rows match, steady or not
    one = _summaries.matching(rows, {"travels": travels[:1], "cfl": 0.2})
    assert sorted(k[0] for k in one) == [1, 2, 3, 4]


def test_committed_3d_summaries_carry_the_3d_plans_settings():
    """The committed 3D grid summaries (`benchmarks/results/wheel3d_grid.csv`, and the
    held-out ones where committed) are what `calibrate --dim 3 --summaries` reads: their rows
    of the current solver version must match the 3D plan's settings (spacing, speed, travel,
    frames, snapshots, precision, bin, mass scaling), so that a calibration on a fresh machine
    finds them instead of asking for hours of SPH. A change of the 3D defaults
    (`sph.WHEEL_RUN_DEFAULTS[3]`) without a grid run at the new settings fails here; rows of
    an older solver are left to the next grid run."""
    import pathlib

    from diffterra import calibrate, sph
    from diffterra.calibrate import _summaries

    results = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    paths = [p for p in (results / "wheel3d_grid.csv", results / "wheel3d_heldout.csv")
             if p.exists()]
    assert paths, "benchmarks/results/wheel3d_grid.csv is missing"
    for path in paths:
        rows = [r for r in _summaries.read_summaries(path)
                if r["solver_version"] == sph.SOLVER_VERSION]
        by_soil = {}
        for r in rows:
            by_soil.setdefault(r["soil"].split(" ")[0], []).append(r)
        for soil, soil_rows in by_soil.items():
            want = _summaries.plan_settings(calibrate.plan_for(soil, dim=3))
            found = _summaries.matching(soil_rows, want)
            assert len(found) == len(soil_rows), (path.name, soil, want, [
                {k: r.get(k) for k in want} for r in soil_rows])
