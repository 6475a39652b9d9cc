"""diffterra inside a vehicle loop: cost per four-wheel evaluation and drive steps per second.

Rows, one run, this machine:
- one four-wheel evaluation (front and rear loads, common slip, warm-started) inside a jitted
  step, cold (eq. 13 start) and warm (previous sinkage);
- the drive simulation (`diffterra.vehicle.simulate_drive`: parked start, transient slip,
  backward-Euler wheel spin) in steps
  per second, forward only and with `jax.grad` of the distance w.r.t. the torque knots;
- the same drive loop in plain Python with a SciPy wheel model (quad + brentq per wheel per
  solve, `diffterra/_validation/scipy_reference.py`, epsrel 1e-8) and the same
  backward-Euler spin solve (brentq), a few steps after the wheels start to turn; its
  distance is compared with diffterra's over those steps.

    python benchmarks/bench_vehicle.py [--steps 100] [--out benchmarks/results/vehicle.md]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy import optimize  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "examples"))

import vehicle as ex  # noqa: E402
from _report import scipy_reference, write_report  # noqa: E402

import diffterra as dt  # noqa: E402
from diffterra import vehicle as V  # noqa: E402

ref = scipy_reference()   # the independent SciPy model

DT = 0.02


def best(fn, *args, repeat=5):
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return min(times)


def scipy_drive(knots, steps, epsrel=1e-8):
    """The drive loop in Python with the SciPy wheel model: the same parked start, transient
    slip (`V.SlipRelaxation` defaults) and backward-Euler spin, solved by brentq."""
    car, soil, angles = ex.CAR, ex.SOIL, ex.ANGLES
    front, rear = (float(x) for x in V.axle_loads(car, 0.0))
    p = ref.params(car.wheel, soil, angles)[2:]
    r, b = float(car.wheel.radius), float(car.wheel.width)
    sigma, tau_d = V.RELAXATION_LENGTH, V.DAMPING_TIME
    torque = np.asarray(V.torque_profile(knots, steps))
    inertia = 4 * float(car.wheel_inertia)

    def axles(s):
        out = [ref.solve(w, s, r, b, *p, epsrel=epsrel) for w in (front, rear)]
        return 2 * sum(o[1] for o in out), 2 * sum(o[3] for o in out)

    s0 = optimize.brentq(lambda s: axles(s)[0], V.MIN_SLIP, 0.0, xtol=1e-14)  # parked
    x = v = omega = 0.0
    kappa = float(V.transient_of_slip(s0))
    for k in range(steps):
        def transient(om, v=v, kappa=kappa):
            kap = (kappa + DT * (r * om - v) / sigma) / (1 + DT * abs(v) / sigma)
            rate = (r * om - v - abs(v) * kap) / sigma
            return kap, float(np.clip(V.slip_of_transient(kap + tau_d * rate), V.MIN_SLIP, 1))

        def residual(om, omega=omega, tau=torque[k]):
            return inertia * (om - omega) / DT - tau + axles(transient(om)[1])[1]

        hi = omega + DT * (abs(torque[k]) + 4e3 * r * float(car.mass) * V.GRAVITY / 4) / inertia
        omega = 0.0 if residual(0.0) >= 0 else optimize.brentq(residual, 0.0, hi, xtol=1e-12)
        kappa, s = transient(omega)
        pull, _ = axles(s)
        v = max(v + DT * pull / float(car.mass), 0.0)
        x += DT * v
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--scipy-steps", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "vehicle.md"))
    args = ap.parse_args(argv)
    car, soil, angles = ex.CAR, ex.SOIL, ex.ANGLES
    front, rear = V.axle_loads(car, 0.0)
    loads = jnp.stack([front, rear])

    @jax.jit
    def four_wheels(slip, guess):
        sol = dt.solve(car.wheel, soil, angles, loads, slip, sinkage_guess=guess)
        return 2 * jnp.sum(sol.drawbar_pull), sol.sinkage, sol.iterations

    guess = four_wheels(0.2, jnp.full(2, jnp.nan))[1]
    t_cold = best(four_wheels, 0.2, jnp.full(2, jnp.nan))
    t_warm = best(four_wheels, 0.201, guess)
    it_cold = int(jnp.sum(four_wheels(0.2, jnp.full(2, jnp.nan))[2]))
    it_warm = int(jnp.sum(four_wheels(0.201, guess)[2]))

    knots = jnp.array([0.0, 1500.0, 2500.0, 2500.0, 1500.0, 0.0])
    steps = args.steps
    fwd = jax.jit(lambda k: ex.drive(k, steps, DT)[0].x)
    grad = jax.jit(jax.grad(lambda k: ex.drive(k, steps, DT)[0].x))
    t_fwd = best(fwd, knots, repeat=3)
    t_grad = best(grad, knots, repeat=3)

    n = args.scipy_steps
    t0 = time.perf_counter()
    push = jnp.full(6, 2500.0)  # a constant torque: the wheels turn from the first step
    x_scipy = scipy_drive(push, n)
    t_scipy = time.perf_counter() - t0
    x_ours = float(jax.jit(lambda k: ex.drive(k, n, DT)[0].x)(push))
    err = abs(x_ours - x_scipy) / max(abs(x_scipy), 1e-300)

    rows = [
        ("4-wheel evaluation in a jitted step, cold start", t_cold, f"{it_cold} iterations"),
        ("4-wheel evaluation, warm start (previous sinkage)", t_warm, f"{it_warm} iterations"),
        (f"drive, forward ({steps} steps)", t_fwd / steps, f"{steps / t_fwd:.0f} steps/s"),
        (f"drive, with grad w.r.t. torque knots ({steps} steps)", t_grad / steps,
         f"{steps / t_grad:.0f} steps/s"),
        (f"drive, Python loop + SciPy wheel model ({n} steps, 2500 N·m)", t_scipy / n,
         f"{n / t_scipy:.2f} steps/s; distance rel. diff {err:.1e}"),
    ]
    lines = ["# Vehicle-loop benchmark", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPU cores, JAX {jax.__version__}"
             f" on {jax.default_backend()}, float64; `python benchmarks/bench_vehicle.py`.", "",
             "| case | time per call/step | notes |", "|---|---:|---|"]
    lines += [f"| {a} | {1e3 * t:.3f} ms | {c} |" for a, t, c in rows]
    lines += ["", f"SciPy loop / diffterra forward: {t_scipy / n / (t_fwd / steps):.0f}× per "
              "step (the SciPy distance over its steps agrees to the stated relative "
              "difference; it uses quad at epsrel 1e-8)."]
    write_report(lines, args.out)
    return 0 if math.isfinite(err) else 1


if __name__ == "__main__":
    raise SystemExit(main())
