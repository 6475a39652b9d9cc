"""A four-wheel vehicle on the paper's 20 % clay: climbing, and a differentiable drive.

    python examples/vehicle.py [--quick] [--out DIR]

1. Quasi-static: axle loads, the common slip that climbs a slope, the steepest slope, and the
   sensitivity of that slope to kc, kφ, n, c, φ (implicit gradients beside central finite
   differences).
2. Dynamic: a longitudinal drive from rest under a motor-torque schedule (`lax.scan`), the
   gradient of the distance travelled w.r.t. the schedule and the soil parameters, and a few
   Adam steps that find the schedule travelling furthest without exceeding a slip limit.

`notebooks/vehicle.ipynb` walks through the same functions with plots. SI units.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402

import diffterra.presets as P  # noqa: E402
from diffterra import vehicle as V  # noqa: E402

SOIL = P.CLAY_W20
ANGLES = P.paper_angles("clay-w20", 5000.0)
#: A pickup-sized vehicle on the paper's tire: about 5.9 kN per wheel.
CAR = V.Vehicle(mass=2400.0, wheelbase=3.2, cg_to_front=1.4, cg_height=0.8,
                wheel=P.PAPER_WHEEL, wheel_inertia=2.0)
SOIL_PARAMETERS = ("kc", "kphi", "n", "c", "phi")
FD_STEPS = {"kc": 100.0, "kphi": 1e-4 * 1886.6e3, "n": 1e-5, "c": 0.1, "phi": 1e-5}


def _soil(**changes):
    return dataclasses.replace(SOIL, **changes)


def climb_table(slopes_deg=(0.0, 5.0, 10.0, 15.0)):
    """Rows (slope [deg], common slip, front/rear load per wheel [N], front/rear sinkage [m])."""
    rows = []
    for deg in slopes_deg:
        res = V.climb_slip(CAR, SOIL, ANGLES, np.radians(deg))
        front, rear = V.axle_loads(CAR, np.radians(deg))
        rows.append((deg, float(res.slip), float(front), float(rear),
                     float(res.front.sinkage), float(res.rear.sinkage), bool(res.converged)))
    return rows


def max_slope_sensitivity():
    """α* [rad], its slip, and dα*/dp for the soil parameters: (implicit, central FD) pairs."""
    alpha, slip = V.max_climb_slope(CAR, SOIL, ANGLES)
    sens = {}
    for name in SOIL_PARAMETERS:
        def f(v, name=name):
            return V.max_climb_slope(CAR, _soil(**{name: v}), ANGLES)[0]
        x, h = getattr(SOIL, name), FD_STEPS[name]
        grad = float(jax.grad(f)(x))
        fd = float((f(x + h) - f(x - h)) / (2 * h))
        sens[name] = (grad, fd)
    return float(alpha), float(slip), sens


# ---------------------------------------------------------------------------------------------
# drive


def drive(knots, steps, dt, soil=SOIL):
    """Final state and trajectory of a drive from rest under `torque_profile(knots, steps)`."""
    return V.simulate_drive(CAR, soil, ANGLES, V.torque_profile(knots, steps), dt=dt)


def distance_gradients(knots, steps, dt):
    """Distance [m] and its gradient w.r.t. the torque knots and the soil parameters."""
    def distance(knots, soil):
        return drive(knots, steps, dt, soil)[0].x

    value, (g_knots, g_soil) = jax.value_and_grad(distance, argnums=(0, 1))(knots, SOIL)
    return float(value), np.asarray(g_knots), {p: float(getattr(g_soil, p))
                                               for p in SOIL_PARAMETERS}


TORQUE_MAX = 4000.0  # N·m at the wheels, all four together


def optimise_schedule(steps, dt, slip_limit=0.25, n_knots=6, iterations=20,
                      learning_rate=0.15):
    """Adam on the torque knots (τ = TORQUE_MAX·sigmoid(u)) maximising the distance with a
    quadratic penalty on slip above `slip_limit`. Returns (history of (distance, max slip),
    best knots)."""
    def knots_of(u):
        return TORQUE_MAX * jax.nn.sigmoid(u)

    def loss(u):
        final, traj = drive(knots_of(u), steps, dt)
        excess = jnp.maximum(traj["slip"] - slip_limit, 0.0)
        return -final.x + 200.0 * jnp.sum(excess**2) * dt, (final.x, jnp.max(traj["slip"]))

    step_fn = jax.jit(jax.value_and_grad(loss, has_aux=True))
    u = jnp.zeros(n_knots)  # start at half the maximum torque: the vehicle moves (a start that
    # leaves it stuck at rest has zero gradient: the drive pins v = 0 under stop_gradient)
    opt = optax.adam(learning_rate)
    state = opt.init(u)
    history = []
    for _ in range(iterations):
        (_, (dist, smax)), g = step_fn(u)
        history.append((float(dist), float(smax)))
        updates, state = opt.update(g, state)
        u = optax.apply_updates(u, updates)
    (_, (dist, smax)), _ = step_fn(u)
    history.append((float(dist), float(smax)))
    return history, np.asarray(knots_of(u))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short drive, few optimiser steps")
    ap.add_argument("--out", help="directory for the plots (PNG)")
    args = ap.parse_args(argv)
    steps, dt, iters = (100, 0.03, 5) if args.quick else (300, 0.02, 20)

    print("Climbing (quasi-static, rigid 4WD, paper's 20 % clay):")
    print(f"{'slope':>6} {'slip':>7} {'W_front':>8} {'W_rear':>8} {'z_front':>8} {'z_rear':>8}")
    for deg, s, wf, wr, zf, zr, ok in climb_table():
        print(f"{deg:5.1f}° {s:7.4f} {wf:8.0f} {wr:8.0f} {1e3 * zf:6.1f}mm {1e3 * zr:6.1f}mm"
              + ("" if ok else "  (not climbable)"))
    alpha, slip, sens = max_slope_sensitivity()
    print(f"\nsteepest slope {np.degrees(alpha):.2f}° at slip {slip:.3f}; sensitivity:")
    print(f"{'param':>6} {'dα*/dp (implicit)':>20} {'central FD':>14}")
    for p, (g, fd) in sens.items():
        print(f"{p:>6} {g:20.6e} {fd:14.6e}")

    knots = jnp.array([0.0, 1500.0, 2500.0, 2500.0, 1500.0, 0.0])
    t0 = time.perf_counter()
    dist, g_knots, g_soil = distance_gradients(knots, steps, dt)
    print(f"\ndrive {steps * dt:.1f} s: distance {dist:.3f} m; d(distance)/d(knot) [m/(N·m)]:",
          np.array2string(g_knots, precision=3), f"({time.perf_counter() - t0:.1f} s)")
    print("d(distance)/d(soil):", {p: f"{v:.3e}" for p, v in g_soil.items()})
    history, best = optimise_schedule(steps, dt, iterations=iters)
    print(f"optimised schedule: distance {history[0][0]:.3f} → {history[-1][0]:.3f} m, "
          f"max slip {history[-1][1]:.3f}; knots [N·m] {np.round(best).tolist()}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(args.out, exist_ok=True)
        fig = plot_drive({"start": knots, "optimised": jnp.asarray(best)}, steps, dt)
        fig.savefig(os.path.join(args.out, "drive.png"), dpi=110)
        plt.close(fig)
        print(f"wrote {os.path.join(args.out, 'drive.png')}")


def plot_drive(schedules: dict, steps, dt):
    """Speed, slip, sinkage and torque over time for each torque schedule (knots)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    t = dt * np.arange(1, steps + 1)
    for label, knots in schedules.items():
        _, traj = drive(knots, steps, dt)
        axes[0, 0].plot(t, traj["v"], label=label)
        axes[0, 1].plot(t, traj["slip"], label=label)
        axes[1, 0].plot(t, 1e3 * np.asarray(traj["sinkage"])[:, 1], label=f"{label} (rear)")
        axes[1, 1].plot(t, V.torque_profile(knots, steps), label=label)
    for ax, ylab in zip(axes.ravel(), ("speed v [m/s]", "slip s [-]", "sinkage z [mm]",
                                       "motor torque at wheels [N·m]")):
        ax.set_ylabel(ylab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time t [s]")
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    main()
