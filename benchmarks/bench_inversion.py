"""Time to fit the six parameters on the paper's 16-condition grid, against SciPy, in one run.

The grid: 2 clays (Table 3, each with its 5000 N angle set of Table 4) × 2 loads × 4 slips,
fitted per clay (8 wheel rows, all six quantities, plus strip-plate curves at 35 and 50 mm),
so one "grid fit" is two fits. Start 30 % off the truth. Data noise-free (error = max relative
parameter error against the truth) and with 1 % / 0.5° noise (error against the tight
optimum found by diffterra LM, reached by all solvers at equal cost).

Rows, all on the same data, the same scaled residual function (diffterra's model, jitted) and
the same start:
- diffterra `inverse.fit` (default "lm": Levenberg–Marquardt stepped on the host around one
  compiled call returning residuals and Jacobian, the Jacobian by forward-mode implicit
  differentiation; time includes the covariance and identifiability analysis), and
  `solver="jaxopt-lm"` (jaxopt's LM, the same iteration compiled as one loop);
- `scipy.optimize.least_squares` (method "trf" and "lm") with finite-difference Jacobians
  ("2-point"), the residual called from Python per evaluation;
- the same with diffterra's exact Jacobian (jitted jacfwd) passed to SciPy, which separates the
  gain of exact derivatives from that of compiling the loop;
- the conventional workflow (noise-free data only, one run): `least_squares` "trf" with
  finite differences on a plain SciPy model of the same equations (quad + brentq,
  `diffterra/_validation/scipy_reference.py`, epsrel 1e-10);
- optimistix's LevenbergMarquardt and Dogleg (when optimistix is installed), the whole loop
  compiled with the same residual.

A first table times the first fit of a process (compilation included) for both LM drivers.

    python benchmarks/bench_inversion.py [--repeat 5] [--no-scipy-model]
        [--out benchmarks/results/inversion.md]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import scipy.optimize as so  # noqa: E402
from _report import scipy_reference, write_report  # noqa: E402

import diffterra as dt  # noqa: E402
import diffterra.presets as P  # noqa: E402
import inverse as inv  # noqa: E402
from inverse._fit import _setup, residual_fn  # noqa: E402
from inverse._params import DEFAULT_FREE, as_dict, as_pytrees  # noqa: E402
from inverse.synthetic import START_FACTORS, synthetic_dataset  # noqa: E402

ref = scipy_reference()   # the independent SciPy model

HERE = os.path.dirname(os.path.abspath(__file__))
TOL = 1e-10



def problems(noise):
    out = []
    for name in ("clay-w15", "clay-w20"):
        soil, angles = P.soil(name), P.paper_angles(name, 5000.0)
        obs, plates = synthetic_dataset(soil, angles, noise=noise,
                                        angle_noise=math.radians(0.5) if noise else 0.0,
                                        seed=11)
        truth = as_dict(soil, angles)
        start = {k: v * START_FACTORS.get(k, 1.0) for k, v in truth.items()}
        out.append((name, obs, plates, truth, start))
    return out


OURS = "diffterra LM (host loop, compiled model + implicit-AD Jacobian)"


def first_fits():
    """Wall time of the first fit of each LM driver in this process (compile included), on
    the 20 % clay's noise-free grid; the parameters' largest relative difference."""
    _, obs, plates, _, start = problems(0.0)[1]
    soil, angles = as_pytrees(start)
    out = {}
    for solver in ("lm", "jaxopt-lm"):
        t0 = time.perf_counter()
        f = inv.fit(obs, plates, soil=soil, angles=angles, solver=solver)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        inv.fit(obs, plates, soil=soil, angles=angles, solver=solver)
        out[solver] = (first, time.perf_counter() - t0, f)
    diff = max(abs(out["lm"][2].params[k] / out["jaxopt-lm"][2].params[k] - 1)
               for k in DEFAULT_FREE)
    return out, diff


def best_of(fn, repeat):
    fn()  # compile / warm up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def problem_setup(obs, plates, start):
    """(config, data, u0) of `inverse.fit`'s default problem, for the solvers run beside it."""
    soil, angles = as_pytrees(start)
    config, data, u0, *_ = _setup(
        obs, plates, free=DEFAULT_FREE, soil=soil, angles=angles, init=None, scales=None,
        weights=None, loss="linear", f_scale=3.0, solver="lm", settings=None,
        quadrature=dt.Quadrature())
    return config, data, u0


def run(noise, repeat, scipy_model):
    probs = problems(noise)
    rows = {}
    # diffterra
    def ours():
        return [inv.fit(o, p, soil=as_pytrees(s)[0], angles=as_pytrees(s)[1])
                for _, o, p, _, s in probs]
    t, fits = best_of(ours, repeat)
    reference = [{k: f.params[k] for k in DEFAULT_FREE} for f in fits]
    rows[OURS] = (
        t, sum(f.iterations for f in fits), [f.params for f in fits], [f.cost for f in fits])

    def jaxopt_lm():
        return [inv.fit(o, p, soil=as_pytrees(s)[0], angles=as_pytrees(s)[1],
                        solver="jaxopt-lm") for _, o, p, _, s in probs]
    t, fits = best_of(jaxopt_lm, repeat)
    rows["diffterra jaxopt LM (whole loop compiled)"] = (
        t, sum(f.iterations for f in fits), [f.params for f in fits], [f.cost for f in fits])

    for label, method, exact in (("SciPy least_squares trf, FD Jacobian", "trf", False),
                                 ("SciPy least_squares lm (MINPACK), FD Jacobian", "lm", False),
                                 ("SciPy least_squares trf, diffterra exact Jacobian", "trf",
                                  True)):
        setups = []
        for _, o, p, _, s in probs:
            config, data, u0 = problem_setup(o, p, s)
            res_u = jax.jit(residual_fn(config))
            jac_u = jax.jit(jax.jacfwd(residual_fn(config)))
            setups.append((config, data, np.asarray(u0), res_u, jac_u))

        def scipy_fit(method=method, exact=exact, setups=setups):
            outs = []
            for config, data, u0, res_u, jac_u in setups:
                fun = lambda u, r=res_u, d=data: np.asarray(r(u, d))  # noqa: E731
                jac = (lambda u, j=jac_u, d=data: np.asarray(j(u, d))) if exact else "2-point"  # noqa: E731
                sol = so.least_squares(fun, u0, jac=jac, method=method, xtol=TOL, ftol=TOL,
                                       gtol=TOL, max_nfev=20000)
                values = config.transform.to_physical(sol.x)
                outs.append((sol, {k: float(v) for k, v in values.items()}))
            return outs
        t, outs = best_of(scipy_fit, repeat)
        iters = sum(int(s.nfev) for s, _ in outs)
        rows[label] = (t, iters, [v for _, v in outs], [float(s.cost) for s, _ in outs])

    rows.update(optimistix_rows(probs, repeat))

    def err(params_list, target):
        return max(abs(pr[k] / tg[k] - 1) for pr, tg in zip(params_list, target)
                   for k in DEFAULT_FREE)

    if noise == 0 and scipy_model:
        t0 = time.perf_counter()
        outs = [_scipy_model_fit(o, p, s) for _, o, p, _, s in probs]
        rows["SciPy least_squares trf, FD Jacobian, SciPy model (quad + brentq)"] = (
            time.perf_counter() - t0, sum(n for _, n, _ in outs), [v for v, _, _ in outs],
            [c for _, _, c in outs])

    target = [t for *_, t, _ in probs] if noise == 0 else reference
    return {label: (t, it, err(pl, target), sum(c)) for label, (t, it, pl, c) in rows.items()}


#: compile time of the first optimistix fit of each solver (filled by `optimistix_rows`)
OPTIMISTIX_COMPILE = {}


def optimistix_rows(probs, repeat):
    """optimistix (the maintained JAX least-squares library, successor of jaxopt) on the same
    residual: its Levenberg–Marquardt and Dogleg, the whole loop compiled. Skipped when
    optimistix is not installed (it is not a diffterra dependency)."""
    try:
        import optimistix as optx
    except ImportError:
        return {}
    rows = {}
    for label, make in (("optimistix LevenbergMarquardt (whole loop compiled)",
                         lambda: optx.LevenbergMarquardt(rtol=TOL, atol=TOL)),
                        ("optimistix Dogleg (whole loop compiled)",
                         lambda: optx.Dogleg(rtol=TOL, atol=TOL))):
        setups = []
        for _, o, p, _, s in probs:
            config, data, u0 = problem_setup(o, p, s)
            res_u = residual_fn(config)
            def solve(u0, data, res_u=res_u, solver=make()):
                sol = optx.least_squares(res_u, solver, u0, args=data, max_steps=1000,
                                         throw=False)
                return sol.value, sol.stats["num_steps"]
            solve = jax.jit(solve)
            t0 = time.perf_counter()
            jax.block_until_ready(solve(u0, data))
            OPTIMISTIX_COMPILE.setdefault(label, []).append(time.perf_counter() - t0)
            setups.append((config, data, u0, solve))

        def fit(setups=setups):
            outs = []
            for config, data, u0, solve in setups:
                u, steps = jax.block_until_ready(solve(u0, data))
                values = config.transform.to_physical(u)
                cost = 0.5 * float(np.sum(np.asarray(residual_fn(config)(u, data)) ** 2))
                outs.append((int(steps), {k: float(v) for k, v in values.items()}, cost))
            return outs
        t, outs = best_of(fit, repeat)
        rows[label] = (t, sum(n for n, _, _ in outs), [v for _, v, _ in outs],
                       [c for *_, c in outs])
    return rows


def _scipy_model_fit(obs, plates, start, epsrel=1e-10):
    """The conventional route: SciPy optimiser, finite differences, SciPy model."""
    config, data, u0 = problem_setup(obs, plates, start)
    observed, mask, inv_scale = (np.asarray(x) for x in (data.observed, data.mask,
                                                         data.inv_scale))

    def fun(u):
        v = {k: float(x) for k, x in config.transform.to_physical(u).items()}
        pred = np.zeros_like(observed)
        for i in range(len(obs)):
            r, b, s = obs.wheel_radius[i], obs.wheel_width[i], obs.slip[i]
            p = (r, b, v["kc"], v["kphi"], v["n"], v["c"], v["phi"], v["K"], v["a0"],
                 v["a1"], v["b0"], v["b1"])
            try:
                z, fx, _, t = ref.solve(obs.load[i], s, *p, epsrel=epsrel)
            except ValueError:  # no root below the radius at this trial point
                z = r
                fx, _, t = ref.forces(z, s, *p, epsrel=epsrel)
            pred[:, i] = (z, fx, t, *ref.angles(z, r, v["a0"], v["a1"], v["b0"], v["b1"], s))
        rw = np.where(mask > 0, (pred - observed) * inv_scale, 0.0).ravel()
        rp = ((v["kc"] / plates.width + v["kphi"]) * plates.sinkage ** v["n"]
              - plates.pressure) * np.asarray(data.plate_inv_scale)
        return np.concatenate([rw, rp])

    sol = so.least_squares(fun, np.asarray(u0), jac="2-point", method="trf", xtol=TOL,
                           ftol=TOL, gtol=TOL, max_nfev=2000)
    values = {k: float(x) for k, x in config.transform.to_physical(sol.x).items()}
    return values, int(sol.nfev), float(sol.cost)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "inversion.md"))
    ap.add_argument("--no-scipy-model", action="store_true",
                    help="skip the slow SciPy-model row (about 2 minutes)")
    args = ap.parse_args(argv)
    lines = ["# Inversion benchmark: the paper's 16-condition grid (2 clays × 8 conditions)", "",
             f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPU "
             f"cores, JAX {jax.__version__} on {jax.default_backend()}, float64. Best of "
             f"{args.repeat} runs after compilation; `python benchmarks/bench_inversion.py`.",
             "", "Iterations: LM iterations for diffterra; residual evaluations (nfev, "
             "excluding Jacobian evaluations) for SciPy.", ""]
    firsts, diff = first_fits()
    lines += ["## First fit of a process (compilation included), 20 % clay grid, noise-free", "",
              "| LM driver | first fit [s] | second fit [s] | iterations |", "|---|---:|---:|---:|"]
    for solver, (first, second, f) in firsts.items():
        lines.append(f"| {solver} | {first:.1f} | {second:.2f} | {f.iterations} |")
    lines += ["", f"Largest relative difference between the two drivers' parameters: {diff:.1e}.",
              ""]
    for noise, title in ((0.0, "noise-free data; error = max relative error against the truth"),
                         (0.01, "1 % / 0.5° noise; error = max relative difference from "
                          "diffterra's optimum")):
        res = run(noise, args.repeat, not args.no_scipy_model)
        base = res[OURS][0]
        lines += [f"## {title}", "",
                  "| solver | time [s] | × diffterra time | iterations / nfev | error | "
                  "total cost |", "|---|---:|---:|---:|---:|---:|"]
        for label, (t, it, e, c) in res.items():
            lines.append(f"| {label} | {t:.3f} | {t / base:.1f} | {it} | {e:.1e} | {c:.4g} |")
        lines.append("")
    if OPTIMISTIX_COMPILE:
        lines += ["First call of each optimistix solver (tracing and compiling its loop with the "
                  "model inside), per clay: " + "; ".join(
                      f"{k.split(' (')[0]} {', '.join(f'{t:.1f}' for t in v)} s"
                      for k, v in OPTIMISTIX_COMPILE.items()) + ".", ""]
    write_report(lines, args.out)


if __name__ == "__main__":
    main()
