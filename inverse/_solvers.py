"""Minimisers of ½‖r(u)‖² over the unconstrained vector u.

- "lm" (default): Levenberg–Marquardt stepped on the host around one compiled model call that
  returns the residuals and their Jacobian (`levenberg_marquardt_host`); compiling the model
  once instead of once per place a solver loop evaluates it cuts the first fit's compile time
  about 2.6-fold (`python benchmarks/bench_inversion.py`, its first table).
- "jaxopt-lm": jaxopt's Levenberg–Marquardt, the same iteration compiled as one loop with the
  model inside (the reference the host loop is tested against). jaxopt is in maintenance mode,
  so this is the only module that imports it.
- "lbfgs", "adam": optax, compiled loops (they need only the gradient).

The compiled ones are `run(residual_fn, u0, data, settings) -> (u, iterations, converged)`.
"""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np

SOLVERS = ("lm", "jaxopt-lm", "lbfgs", "adam")


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Static solver options.

    - `maxiter`: iteration cap (default per solver: LM 100, L-BFGS 500, Adam 5000);
    - `xtol`: LM stops when a step changes u by ≤ xtol·(‖u‖ − xtol) (jaxopt's form);
    - `gtol`: stop when the gradient of the cost w.r.t. u is ≤ gtol (∞-norm for LM, 2-norm
      for the optax solvers);
    - `ftol`: "lm" only: stop when an accepted step's actual and predicted reductions of the
      cost are both ≤ ftol·cost (MINPACK's test, SciPy's `ftol`); 0 switches it off;
    - `damping`: LM's initial damping relative to max diag(JᵀJ) (Madsen–Nielsen's τ; jaxopt's
      default 1e-6. Larger values saved a few iterations in development but led one start
      with missing values onto the a0 + a1 = 1 bound);
    - `learning_rate`: Adam only;
    - `scaled`: "lm" only: damp with μ·D, D the running maximum of diag(JᵀJ) (Marquardt's
      scaling, as MINPACK's lmder), and double μ on each rejected step; False: jaxopt's μ·I
      and its doubling of the doubling factor (with `max_step=inf`, jaxopt's steps exactly);
    - `max_step`: "lm" only: a step longer than this in any unconstrained coordinate is
      shortened to it (2: a positive parameter changes by at most e² ≈ 7.4× a step). From a
      start far off, the first Gauss–Newton steps otherwise overshoot by orders of magnitude
      and the damping they provoke takes tens of steps to unwind (13 against 35–40 iterations
      on the benchmark grid, `benchmarks/results/inversion.md`).
    """

    maxiter: int | None = None
    xtol: float = 1e-10
    gtol: float = 1e-10
    ftol: float = 1e-10
    max_step: float = 2.0
    damping: float = 1e-6
    learning_rate: float = 0.02
    scaled: bool = True


_DEFAULT_MAXITER = {"lm": 100, "jaxopt-lm": 100, "lbfgs": 500, "adam": 5000}


def run(solver: str, residual_fn, u0, data, settings: SolverSettings):
    """A compiled solver loop (every solver but the host-stepped "lm")."""
    if solver not in SOLVERS or solver == "lm":
        raise ValueError(f"no compiled loop for solver {solver!r}; choose from "
                         f"{', '.join(SOLVERS[1:])}")
    maxiter = settings.maxiter or _DEFAULT_MAXITER[solver]
    return {"jaxopt-lm": _levenberg_marquardt, "lbfgs": _lbfgs, "adam": _adam}[solver](
        residual_fn, u0, data, settings, maxiter)


def _levenberg_marquardt(residual_fn, u0, data, settings, maxiter):
    with warnings.catch_warnings():  # its maintenance-mode notice, once per process
        warnings.simplefilter("ignore", DeprecationWarning)
        import jaxopt

    lm = jaxopt.LevenbergMarquardt(
        residual_fun=residual_fn, maxiter=maxiter, stop_criterion="madsen-nielsen",
        xtol=settings.xtol, gtol=settings.gtol, materialize_jac=True, solver="cholesky",
        damping_parameter=settings.damping, implicit_diff=False, jit=True)
    u, state = lm.run(u0, data)
    return u, state.iter_num, state.iter_num < maxiter


def levenberg_marquardt_host(point, u0, settings: SolverSettings):
    """Levenberg–Marquardt stepped on the host around a compiled model: `point(u)` returns a
    dict with the residual vector "residuals" and the Jacobian "jac_u" ∂r/∂u, both from one
    compiled call. Returns (u, iterations, converged).

    With `SolverSettings(scaled=False, max_step=inf)` the same iteration as
    `jaxopt.LevenbergMarquardt` (`materialize_jac=True`, Cholesky, stop_criterion
    "madsen-nielsen"; Madsen & Nielsen, *Introduction to Optimization and Data Fitting*, 2010,
    sec. 6.2): damping μ₀ = τ·max diag(JᵀJ); step (JᵀJ + μI)δ = −Jᵀr; gain ratio
    ϱ = (F − F_new)/(−Jᵀr·δ − ½δᵀJᵀJδ) (the decrease the quadratic model predicts; equal to
    ½δᵀ(μδ − Jᵀr) for the unshortened step); accept if ϱ > 0 and μ ← μ·max(1/3,
    1 − (2ϱ − 1)³), else μ ← 2^k μ. Stop when ‖Jᵀr‖∞ ≤ gtol or ‖δ‖ ≤ xtol(‖u‖ − xtol)
    (jaxopt's form), after at least one step, or on MINPACK's ftol test. The default
    (`scaled`, `max_step` 2) damps with μ·D (D the running maximum of diag(JᵀJ), μ₀ = τ),
    doubles μ on a rejection and shortens steps to |δu|∞ ≤ max_step. The 6 × 6 algebra runs in
    float64 NumPy; jaxopt's own loop, run from Python, spent ~10 ms per iteration dispatching
    small operations."""
    maxiter = settings.maxiter or _DEFAULT_MAXITER["lm"]
    cap = 2.0**32

    def evaluate(u):
        out = point(jnp.asarray(u, u0.dtype))
        r = np.asarray(out["residuals"], np.float64)
        jac = np.asarray(out["jac_u"], np.float64)
        return r, jac.T @ jac, jac.T @ r

    u = np.asarray(u0, np.float64)
    r, jtj, g = evaluate(u)
    if settings.scaled:   # μ relative to each parameter's own curvature
        scale = np.maximum(np.diag(jtj), np.finfo(float).tiny)
        mu = settings.damping
    else:
        scale = np.ones(u.size)
        mu = settings.damping * float(np.max(np.diag(jtj)))
    nu = 2.0
    k = 0
    while k < maxiter:
        cost = 0.5 * float(r @ r)
        a = jtj + mu * np.diag(scale)
        try:
            delta = -_cho_solve(a, g)
        except np.linalg.LinAlgError:  # not positive definite in floating point
            delta = -np.linalg.lstsq(a, g, rcond=None)[0]
        k += 1
        big = float(np.max(np.abs(delta)))
        if big > settings.max_step:   # a bounded step in u (the model's prediction below
            delta = delta * (settings.max_step / big)   # is that of the shortened step)
        u_new = u + delta
        r_new, jtj_new, g_new = evaluate(u_new)
        denom = -float(g @ delta) - 0.5 * float(delta @ (jtj @ delta))   # predicted decrease
        ok = denom != 0 and np.all(np.isfinite(jtj_new)) and np.all(np.isfinite(g_new))
        # a trial point whose Jacobian is not finite is rejected (the damping grows)
        gain = (cost - 0.5 * float(r_new @ r_new)) / denom if ok else -1.0
        if gain > 0:
            u, r, jtj, g = u_new, r_new, jtj_new, g_new
            if settings.scaled:
                scale = np.maximum(scale, np.diag(jtj))
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
            # MINPACK's ftol test: actual and predicted reduction both below ftol·cost
            if cost - 0.5 * float(r @ r) <= settings.ftol * cost and denom <= settings.ftol * cost:
                break
        else:
            mu = min(mu * nu, cap)
            nu = min(2.0 * nu, cap) if not settings.scaled else 2.0
        if (np.max(np.abs(g)) <= settings.gtol
                or np.linalg.norm(delta) <= settings.xtol * (np.linalg.norm(u) - settings.xtol)):
            break
    return jnp.asarray(u, u0.dtype), k, k < maxiter


def _cho_solve(a, b):
    """Solve a x = b for symmetric positive definite a (Cholesky)."""
    low = np.linalg.cholesky(a)
    return np.linalg.solve(low.T, np.linalg.solve(low, b))


def _cost(residual_fn):
    def cost(u, data):
        r = residual_fn(u, data)
        return 0.5 * jnp.sum(r * r)
    return cost


def _optax_loop(optimizer, cost, u0, data, settings, maxiter, with_state):
    import optax

    value_and_grad = (optax.value_and_grad_from_state(cost) if with_state
                      else jax.value_and_grad(cost))

    def cond(carry):
        _, _, k, g_norm = carry
        return (k < maxiter) & (g_norm > settings.gtol)

    def body(carry):
        u, opt_state, k, _ = carry
        if with_state:
            value, grad = value_and_grad(u, data, state=opt_state)
            updates, opt_state = optimizer.update(
                grad, opt_state, u, value=value, grad=grad,
                value_fn=lambda v: cost(v, data))
        else:
            value, grad = value_and_grad(u, data)
            updates, opt_state = optimizer.update(grad, opt_state, u)
        return u + updates, opt_state, k + 1, jnp.linalg.norm(grad)

    carry = (u0, optimizer.init(u0), jnp.asarray(0), jnp.asarray(jnp.inf, u0.dtype))
    u, _, k, g_norm = jax.lax.while_loop(cond, body, carry)
    return u, k, g_norm <= settings.gtol


def _lbfgs(residual_fn, u0, data, settings, maxiter):
    import optax

    return _optax_loop(optax.lbfgs(), _cost(residual_fn), u0, data, settings, maxiter, True)


def _adam(residual_fn, u0, data, settings, maxiter):
    import optax

    return _optax_loop(optax.adam(settings.learning_rate), _cost(residual_fn), u0, data,
                       settings, maxiter, False)
