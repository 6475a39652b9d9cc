"""A four-wheel vehicle on the paper's 20 % clay: climbing, and a differentiable drive.

    python examples/vehicle.py [--quick] [--out DIR]

1. Quasi-static: axle loads, the common slip that climbs a slope, the steepest slope, and the
   sensitivity of that slope to kc, kφ, n, c, φ (implicit gradients beside central finite
   differences).
2. Dynamic: a drive from rest under a motor-torque schedule (`lax.scan`, transient slip with a
   relaxation length: no stick-slip chatter at the start), the gradient of the distance
   travelled w.r.t. the schedule and the soil parameters, and the schedule of least motor
   energy that covers a given distance in a given time under a slip limit (SLSQP on exact
   gradients; an interior optimum, checked against finite differences there).

`notebooks/vehicle.ipynb` walks through the same functions with plots. SI units.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

import diffterra.presets as P  # noqa: E402
from diffterra import vehicle as V  # noqa: E402
from diffterra._compilation_cache import enable_compilation_cache  # noqa: E402

SOIL = P.CLAY_W20
ANGLES = P.paper_angles("clay-w20", 5000.0)
#: A pickup-sized vehicle on the paper's tire: about 5.9 kN per wheel.
CAR = V.Vehicle(mass=2400.0, wheelbase=3.2, cg_to_front=1.4, cg_height=0.8,
                wheel=P.PAPER_WHEEL, wheel_inertia=2.0)
SOIL_PARAMETERS = ("kc", "kphi", "n", "c", "phi")
FD_STEPS = {"kc": 100.0, "kphi": 1e-4 * 1886.6e3, "n": 1e-5, "c": 0.1, "phi": 1e-5}
#: The example's torque ramp [N·m] at the wheels, all four together (knots over the drive).
RAMP = (0.0, 1500.0, 2500.0, 2500.0, 1500.0, 0.0)
TORQUE_MAX = 4000.0  # N·m, the motor's limit at the wheels (all four)


def _soil(**changes):
    return dataclasses.replace(SOIL, **changes)


def climb_table(slopes_deg=(0.0, 5.0, 10.0, 15.0)):
    """Rows (slope [deg], common slip, front/rear load per wheel [N], front/rear sinkage [m],
    converged): one batched call (one compilation) for all slopes."""
    alpha = jnp.radians(jnp.asarray(slopes_deg, float))
    res = V.climb_slip(CAR, SOIL, ANGLES, alpha)
    front, rear = V.axle_loads(CAR, alpha)
    return [(float(d), float(s), float(wf), float(wr), float(zf), float(zr), bool(ok))
            for d, s, wf, wr, zf, zr, ok in zip(slopes_deg, res.slip, front, rear,
                                                 res.front.sinkage, res.rear.sinkage,
                                                 res.converged)]


@jax.jit
def _steepest(soil):
    """(α*, slip at α*) and dα*/d(soil) in one compiled function."""
    def steepest(s):
        alpha, slip = V.max_climb_slope(CAR, s, ANGLES)
        return alpha, (alpha, slip)

    # forward mode: six soil parameters are six tangents, and it compiles faster than the
    # reverse mode through the nested solves
    grad, (alpha, slip) = jax.jacfwd(steepest, has_aux=True)(soil)
    return alpha, slip, grad


def max_slope_sensitivity():
    """α* [rad], its slip, and dα*/dp for the soil parameters: (implicit, central FD) pairs."""
    alpha, slip, grad = _steepest(SOIL)
    sens = {}
    for name in SOIL_PARAMETERS:
        x, h = getattr(SOIL, name), FD_STEPS[name]
        fd = (float(_steepest(_soil(**{name: x + h}))[0])
              - float(_steepest(_soil(**{name: x - h}))[0])) / (2 * h)
        sens[name] = (float(getattr(grad, name)), fd)
    return float(alpha), float(slip), sens


# ---------------------------------------------------------------------------------------------
# drive


def drive(knots, steps, dt, soil=SOIL):
    """Final state and trajectory of a drive from rest (parked, `V.at_rest`) under
    `torque_profile(knots, steps)`. No checkpointing: the example differentiates in forward
    mode, where rematerialisation saves no memory and only adds trace and compile time."""
    return V.simulate_drive(CAR, soil, ANGLES, V.torque_profile(knots, steps), dt=dt,
                            checkpoint=False)


def _outputs(knots, soil, steps, dt):
    """(distance [m], motor energy ∫ τ ω dt [J], slip at each step [-]) as one vector, and
    the trajectory (with the torque)."""
    torque = V.torque_profile(knots, steps)
    final, traj = drive(knots, steps, dt, soil)
    energy = jnp.sum(torque * traj["omega"]) * dt
    traj = dict(traj, torque=torque)
    return jnp.concatenate([jnp.stack([final.x, energy]), traj["slip"]]), traj


@functools.cache
def drive_jacobian(steps, dt):
    """A compiled function of (knots, soil) → (outputs, Jacobians w.r.t. knots and soil,
    trajectory): the one drive compilation the example uses (forward mode; 6 knots + 6 soil
    parameters are 12 tangents). Outputs: distance, energy, then the slip at each step."""
    def fn(knots, soil):
        def with_value(k, s):
            out, traj = _outputs(k, s, steps, dt)
            return out, (out, traj)

        (jk, js), (out, traj) = jax.jacfwd(with_value, argnums=(0, 1), has_aux=True)(knots,
                                                                                       soil)
        return out, jk, js, traj
    return jax.jit(fn)


def distance_gradients(knots, steps, dt):
    """Distance [m] and its gradient w.r.t. the torque knots and the soil parameters."""
    out, jk, js, _ = drive_jacobian(steps, dt)(jnp.asarray(knots, float), SOIL)
    return float(out[0]), np.asarray(jk[0]), {p: float(getattr(js, p)[0])
                                             for p in SOIL_PARAMETERS}


def least_energy_schedule(steps, dt, distance, slip_limit=0.2, n_knots=6, max_iterations=50):
    """The torque knots in [0, TORQUE_MAX] of least motor energy E = ∫ τ ω dt [J] that cover
    `distance` [m] in the drive's time (x(t_end) ≥ D) with the slip at every step ≤
    `slip_limit`: SLSQP on exact gradients (knots scaled to [0, 1]). Returns a dict: knots,
    distance, energy, max slip, iterations, the start, and the gradient check at the optimum
    (dx/dknots and dE/dknots, AD against central differences of 1 N·m)."""
    fn = drive_jacobian(steps, dt)
    cache = {}

    def evaluate(u):
        key = u.tobytes()
        if key not in cache:
            out, jk, _, _ = fn(jnp.asarray(u * TORQUE_MAX), SOIL)
            cache[key] = (np.asarray(out), np.asarray(jk) * TORQUE_MAX)
        return cache[key]

    e0 = float(fn(jnp.asarray(RAMP), SOIL)[0][1])  # energy scale: the example's ramp
    constraints = [
        {"type": "ineq", "fun": lambda u: evaluate(u)[0][0] / distance - 1.0,
         "jac": lambda u: evaluate(u)[1][0] / distance},
        {"type": "ineq", "fun": lambda u: 1.0 - evaluate(u)[0][2:] / slip_limit,
         "jac": lambda u: -evaluate(u)[1][2:] / slip_limit},
    ]
    start = np.full(n_knots, 0.5)
    res = scipy.optimize.minimize(lambda u: evaluate(u)[0][1] / e0, start,
                                  jac=lambda u: evaluate(u)[1][1] / e0, method="SLSQP",
                                  bounds=[(0.0, 1.0)] * n_knots, constraints=constraints,
                                  options={"maxiter": max_iterations, "ftol": 1e-10})
    knots = np.asarray(res.x) * TORQUE_MAX
    out, jk, _, traj = fn(jnp.asarray(knots), SOIL)
    fd = np.zeros((2, n_knots))
    for i in range(n_knots):
        e = np.zeros(n_knots)
        e[i] = 1.0
        up, down = fn(jnp.asarray(knots + e), SOIL)[0], fn(jnp.asarray(knots - e), SOIL)[0]
        fd[:, i] = np.asarray(up[:2] - down[:2]) / 2.0
    interior = (knots > 1e-3 * TORQUE_MAX) & (knots < (1 - 1e-3) * TORQUE_MAX)
    return {"knots": knots, "distance": float(out[0]), "energy": float(out[1]),
            "max_slip": float(jnp.max(traj["slip"])), "iterations": int(res.nit),
            "evaluations": len(cache), "success": bool(res.success), "message": res.message,
            "interior": interior, "grad": np.asarray(jk[:2]), "fd": fd, "trajectory": traj,
            "start": start * TORQUE_MAX, "e0": e0, "target": distance,
            "slip_limit": slip_limit}


def distance_slice(result, steps, dt, offsets=(-1.0, -0.5, 0.0, 0.5, 1.0), span=400.0):
    """A slice through the optimum at the required distance: the optimal knots moved by
    t·`span` [N·m] along "earlier vs later torque" (a linear tilt over the free knots, its
    component along dx/dknots removed), then scaled by λ so that the distance is the target
    again (one Newton step on λ: the distance is nearly linear in λ here). Rows (t, energy
    [J], distance [m], knots): along it the energy has its minimum at t = 0 if the optimum is
    interior."""
    fn = drive_jacobian(steps, dt)
    knots = result["knots"]
    free = result["interior"]
    g = np.where(free, result["grad"][0], 0.0)          # dx/dknots on the free knots
    tilt = np.where(free, np.linspace(1.0, -1.0, knots.size), 0.0)
    tilt -= g * (tilt @ g) / (g @ g)
    tilt *= span / np.max(np.abs(tilt))
    rows = []
    for t in offsets:
        k = np.clip(knots + t * tilt, 0.0, TORQUE_MAX)
        # restore x = D by scaling the schedule
        out, jk, _, _ = fn(jnp.asarray(k), SOIL)
        lam = 1.0 - (float(out[0]) - result["target"]) / float(np.asarray(jk[0]) @ k)
        out = fn(jnp.asarray(np.clip(lam * k, 0.0, TORQUE_MAX)), SOIL)[0]
        rows.append((float(t), float(out[1]), float(out[0]), np.clip(lam * k, 0, TORQUE_MAX)))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short drive (3 s), fewer iterations")
    ap.add_argument("--out", help="directory for the plots (PNG)")
    args = ap.parse_args(argv)
    # a second run reuses the compiled solves (DIFFTERRA_COMPILATION_CACHE=0: off)
    enable_compilation_cache()
    # drive settings: steps, time step [s], distance to cover [m] in steps·dt seconds
    steps, dt, target, iters = (100, 0.03, 2.0, 40) if args.quick else (300, 0.02, 6.0, 80)
    t_start = time.perf_counter()

    def lap(label, t=[t_start]):  # noqa: B006 (a running clock)
        now = time.perf_counter()
        print(f"  [{label}: {now - t[0]:.1f} s]")
        t[0] = now

    print("Climbing (quasi-static, rigid 4WD, paper's 20 % clay):")
    print(f"{'slope':>6} {'slip':>7} {'W_front':>8} {'W_rear':>8} {'z_front':>8} {'z_rear':>8}")
    for deg, s, wf, wr, zf, zr, ok in climb_table():
        print(f"{deg:5.1f}° {s:7.4f} {wf:8.0f} {wr:8.0f} {1e3 * zf:6.1f}mm {1e3 * zr:6.1f}mm"
              + ("" if ok else "  (not climbable)"))
    lap("climb table")
    alpha, slip, sens = max_slope_sensitivity()
    lap("steepest slope and its gradient")
    print(f"\nsteepest slope {np.degrees(alpha):.2f}° at slip {slip:.3f}; sensitivity:")
    print(f"{'param':>6} {'dα*/dp (implicit)':>20} {'central FD':>14}")
    for p, (g, fd) in sens.items():
        print(f"{p:>6} {g:20.6e} {fd:14.6e}")

    knots = jnp.asarray(RAMP)
    t0 = time.perf_counter()
    dist, g_knots, g_soil = distance_gradients(knots, steps, dt)
    print(f"\ndrive from rest, {steps * dt:.1f} s under the ramp {list(RAMP)} N·m: distance "
          f"{dist:.3f} m; d(distance)/d(knot) [m/(N·m)]:",
          np.array2string(g_knots, precision=3), f"({time.perf_counter() - t0:.1f} s)")
    print("d(distance)/d(soil):", {p: f"{v:.3e}" for p, v in g_soil.items()})

    lap("drive and its Jacobian")
    best = least_energy_schedule(steps, dt, target, max_iterations=iters)
    print(f"\nleast motor energy to cover {target:.1f} m in {steps * dt:.1f} s (slip ≤ "
          f"{best['slip_limit']}): {best['energy'] / 1e3:.3f} kJ (the ramp: "
          f"{best['e0'] / 1e3:.3f} kJ for {dist:.3f} m), distance {best['distance']:.4f} m, "
          f"max slip {best['max_slip']:.3f}; SLSQP {best['iterations']} iterations, "
          f"{best['evaluations']} evaluations: {best['message']}")
    print("optimised knots [N·m]:", np.round(best["knots"]).tolist(),
          f"({int(best['interior'].sum())} of {best['interior'].size} inside their bounds)")
    print("gradient at the optimum, AD against central FD (1 N·m):")
    for label, row in (("dx/dknot [m/(N·m)]", 0), ("dE/dknot [J/(N·m)]", 1)):
        err = np.max(np.abs(best["grad"][row] - best["fd"][row])
                     / np.maximum(np.abs(best["fd"][row]), 1e-300))
        print(f"  {label:>20}: AD {np.array2string(best['grad'][row], precision=4)}, "
              f"max rel. diff. {err:.1e}")
    lap("least-energy schedule")
    cut = distance_slice(best, steps, dt)
    e_min = min(r[1] for r in cut)
    print("slice at the required distance (energy − the optimum's, per tilt t): "
          + ", ".join(f"{t:+.2f}: {e - best['energy']:+.1f} J" for t, e, _, _ in cut)
          + f"; lowest at t = {[r[0] for r in cut if r[1] == e_min][0]:+.2f}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(args.out, exist_ok=True)
        fig = plot_drive({"ramp": knots, "least energy": jnp.asarray(best["knots"])}, steps,
                         dt, best, cut)
        fig.savefig(os.path.join(args.out, "drive.png"), dpi=110)
        plt.close(fig)
        print(f"wrote {os.path.join(args.out, 'drive.png')}")
    print(f"total {time.perf_counter() - t_start:.0f} s")


def plot_drive(schedules: dict, steps, dt, best=None, cut=None):
    """Torque, speed, slip and sinkage over time for each torque schedule (knots); with the
    least-energy result, its slice at the required distance (`distance_slice`): energy
    against the tilt, and the schedules along it."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    t = dt * np.arange(1, steps + 1)
    fn = drive_jacobian(steps, dt)
    for label, knots in schedules.items():
        traj = fn(jnp.asarray(knots, float), SOIL)[3]
        axes[0, 0].plot(t, traj["torque"], label=label)
        axes[0, 1].plot(t, traj["v"], label=label)
        axes[1, 0].plot(t, traj["slip"], label=label)
        axes[1, 1].plot(t, 1e3 * np.asarray(traj["sinkage"])[:, 1], label=f"{label} (rear)")
    for ax, ylab in zip((axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]),
                        ("motor torque at the wheels [N·m]", "speed v [m/s]",
                         "slip s [-] (transient)", "sinkage z [mm]")):
        ax.set_ylabel(ylab)
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if best is not None and cut is not None:
        t_cut, energy, _, knot_sets = zip(*cut)
        ax = axes[0, 2]
        ax.plot(t_cut, (np.array(energy) - best["energy"]), "o-", color="C1")
        ax.plot([0.0], [0.0], "k*", ms=12, label="optimum")
        ax.set_xlabel("position t along the slice (a tilt of the knots: distance_slice)")
        ax.set_ylabel("motor energy − optimum [J]")
        ax.set_title(f"at the required distance {best['target']:.1f} m")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax = axes[1, 2]
        knot_t = np.linspace(0.0, steps * dt, len(best["knots"]))
        for t, k in zip(t_cut, knot_sets):
            ax.plot(knot_t, k, color="C1" if t == 0 else "0.6", lw=2 if t == 0 else 1)
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("torque knots along the slice [N·m]")
        ax.grid(alpha=0.3)
    else:
        axes[0, 2].axis("off")
        axes[1, 2].axis("off")
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    main()
