"""Minimisers of ½‖r(u)‖² over the unconstrained vector u, all jit-compatible.

jaxopt is in maintenance mode, so this is the only module that imports it: replacing the
Levenberg–Marquardt solver later touches nothing else. optax's L-BFGS and Adam are the
alternatives (`solver="lbfgs"` / `"adam"`).

Each solver is `run(residual_fn, u0, data, settings) -> (u, iterations, converged)`.
"""

from __future__ import annotations

import dataclasses
import warnings

import jax
import jax.numpy as jnp

SOLVERS = ("lm", "lbfgs", "adam")


@dataclasses.dataclass(frozen=True)
class SolverSettings:
    """Static solver options.

    - `maxiter`: iteration cap (default per solver: LM 100, L-BFGS 500, Adam 5000);
    - `xtol`: LM stops when a step changes u by ≤ xtol·(‖u‖ + xtol);
    - `gtol`: stop when the gradient of the cost w.r.t. u is ≤ gtol (∞-norm for LM, 2-norm
      for the optax solvers);
    - `damping`: LM's initial damping relative to max diag(JᵀJ) (Madsen–Nielsen's τ; jaxopt's
      default 1e-6. Larger values saved a few iterations in development but led one start
      with missing values onto the a0 + a1 = 1 bound);
    - `learning_rate`: Adam only.
    """

    maxiter: int | None = None
    xtol: float = 1e-10
    gtol: float = 1e-10
    damping: float = 1e-6
    learning_rate: float = 0.02


_DEFAULT_MAXITER = {"lm": 100, "lbfgs": 500, "adam": 5000}


def run(solver: str, residual_fn, u0, data, settings: SolverSettings):
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose from {', '.join(SOLVERS)}")
    maxiter = settings.maxiter or _DEFAULT_MAXITER[solver]
    return {"lm": _levenberg_marquardt, "lbfgs": _lbfgs, "adam": _adam}[solver](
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
