"""The benchmarks' shared harness: the one place where a report is printed and written, the
folders, the independent SciPy model, and the timings more than one benchmark takes (SPH
throughput, whether a wheel run is cached)."""

from __future__ import annotations

import importlib.util
import os
import subprocess

#: benchmarks/ (the lasting benchmarks; one-off studies in benchmarks/studies/), the reports'
#: folder and the repository
BENCHMARKS = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(BENCHMARKS, "results")
REPO = os.path.dirname(BENCHMARKS)
_REFERENCE = os.path.join(REPO, "diffterra", "_validation", "scipy_reference.py")


def scipy_reference():
    """This tree's independent SciPy model (`diffterra._validation.scipy_reference`), loaded
    from its file: a benchmark that measures another checkout's diffterra (`--baseline`, whose
    package may predate the module) checks both against the same reference."""
    spec = importlib.util.spec_from_file_location("scipy_reference", _REFERENCE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_report(lines, path: str, *, echo: bool = True) -> None:
    """Write the report `lines` (joined by newlines) to `path`, making its folder; print the
    report when `echo`, and the path written."""
    text = "\n".join(lines).rstrip("\n") + "\n"
    if echo:
        print(text)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)
    print(f"wrote {path}")


def commit_of(tree: str) -> str:
    """The short commit of a checkout (for the report), or "?" outside git."""
    out = subprocess.run(["git", "-C", tree, "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True)
    return out.stdout.strip() or "?"


def parse_conditions(text: str) -> list:
    """`soil:load:slip` triples, comma separated (the benchmarks' `--conditions`) →
    [(soil, load [N], slip [-])]; a malformed item raises ValueError naming it."""
    out = []
    for item in text.split(","):
        parts = item.split(":")
        if len(parts) != 3:
            raise ValueError(f"condition {item!r}: expected soil:load:slip")
        out.append((parts[0], float(parts[1]), float(parts[2])))
    return out


def smoothed_range(run, last: int) -> float:
    """Max − min [mm] of a wheel run's sinkage over its `last` frames, smoothed as the steady
    rule smooths it (`sph.savgol` over `smooth_travel` of travel)."""
    import numpy as np

    from diffterra import sph

    z = 1e3 * np.asarray(run.series["sinkage"])
    x = np.asarray(run.series["x"])
    smooth = sph.steady_window.__kwdefaults__["smooth_travel"]
    window = max(5, int(round(smooth / np.median(np.diff(x[-last:])))) | 1)
    return float(np.ptp(sph.savgol(z, window)[-last:]))


def pair_cells(a: dict, b: dict, load: float) -> str:
    """Table cells comparing two wheel-run summaries (`a` the reference): sinkage, drawbar
    pull (its change as a share of the load W [N]) and torque, each "a / b | change"."""
    return (f"{1e3 * a['sinkage_m']:.1f} / {1e3 * b['sinkage_m']:.1f} | "
            f"{100 * (b['sinkage_m'] / a['sinkage_m'] - 1):+.1f} % | "
            f"{a['drawbar_pull_N']:.0f} / {b['drawbar_pull_N']:.0f} | "
            f"{100 * (b['drawbar_pull_N'] - a['drawbar_pull_N']) / load:+.2f} % | "
            f"{a['torque_Nm']:.0f} / {b['torque_Nm']:.0f} | "
            f"{100 * (b['torque_Nm'] / a['torque_Nm'] - 1):+.1f} % | ")


def plan_settings(travel: float | None = None) -> dict:
    """The calibration's wheel settings (`Plan().wheel_settings()`), over `travel` [m] (None:
    its own 0.8 m) with the frames scaled to keep the travel per frame (160 at 1.6 m), so
    that the benchmarks' longer runs share one cache key."""
    from diffterra.calibrate import Plan

    out = Plan().wheel_settings()
    if travel is not None:
        out["frames"] = int(round(out["frames"] * travel / out["travel"]))
        out["travel"] = float(travel)
    return out


def bulldozing(run) -> dict:
    """How a wheel run's heap and pull evolve over its kept snapshots (the last frames):
    `heap_m2` the heap's area ahead in the last one [m² per unit width], `heap_growth_m`
    its least-squares slope against the wheel's travel [m²/m = m: the soil layer gathered
    per metre, to set against the rut depth], `pull_trend_N_per_m` the slope of the drawbar
    pull (for the wheel width) against the travel over the same frames [N/m];
    `sph.rut_and_bow_wave` via `WheelRun.rut`."""
    import numpy as np

    k = len(run.snapshots)
    xs = np.array([s["wheel_centre"][0] for s in run.snapshots])
    areas = np.array([run.rut(i)["bow_wave_area_m2"] for i in range(k)])
    x = np.asarray(run.series["x"])[-k:]
    pull = np.asarray(run.series["drawbar_pull"])[-k:]
    return {"heap_m2": float(areas[-1]), "heap_growth_m": float(np.polyfit(xs, areas, 1)[0]),
            "pull_trend_N_per_m": float(np.polyfit(x, pull, 1)[0])}


def best_time(fn, *args, repeat: int = 5, min_time: float = 0.2) -> float:
    """Best of `repeat` timings [s per call] of the jitted `fn(*args)`, each averaging the calls
    made in at least `min_time` seconds, after one call to compile and warm up."""
    import time

    import jax
    import numpy as np

    jax.block_until_ready(fn(*args))
    best = np.inf
    for _ in range(repeat):
        n, t0 = 0, time.perf_counter()
        while True:
            jax.block_until_ready(fn(*args))
            n += 1
            if time.perf_counter() - t0 > min_time:
                break
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def sph_throughput(scene, steps=200, repeat=2):
    """(particle-steps/s, s/step, failure flags) of `sph.advance` over `steps` steps of
    `scene` after a warm-up run, best of `repeat`."""
    import time

    import jax
    import numpy as np

    from diffterra import sph

    state = sph.advance(scene.state, scene.soil, scene.cfg, steps)
    jax.block_until_ready(state.x)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = sph.advance(state, scene.soil, scene.cfg, steps)
        jax.block_until_ready(out.x)
        best = min(best, time.perf_counter() - t0)
    return scene.cfg.n * steps / best, best / steps, int(out.flags)


def wheel_run_cached(soil, load, slip, cache, settings) -> bool:
    """Whether `sph.wheel_run(soil, load=..., slip=..., **settings)`'s run at the settings'
    travel is in `cache` (the run's defaults for depth, radius, width and float32 where
    `settings` has none; a longer rerun, up to `max_travel`, is not looked for)."""
    from diffterra import sph
    from diffterra.sph._runs import _cache_path, _soil_of, _wheel_params

    name, sp = _soil_of(soil)
    kw = {k: sph.wheel_run.__kwdefaults__[k] for k in ("depth", "radius", "width", "float32")}
    kw.update(settings)
    kw.pop("max_travel", None)   # how far a rerun may go: not part of the run's cache key
    return os.path.exists(_cache_path(cache, "wheel", _wheel_params(name, sp, load, slip, **kw)))
