"""Single-wheel runs as plain data, cached on disk by their parameters.

`wheel_run(...)` builds the `wheel_test` scene, runs it, and returns a `WheelRun`: the
steady-state summary (the CLI's JSON keys), the per-frame time series and snapshots of the
last frames (particle positions, stresses and contact forces, wheel centre) from which the rim
profile, the direct contact angles and the stress images are made. With `cache_dir` a run is
stored as one `.npz` named by a hash of everything that determines it (scene parameters, soil
values, dtype, `SOLVER_VERSION`), so a re-run with the same parameters loads it instead.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time

import numpy as np

from ._material import SPH_SOILS, SPHSoil
from ._scenes import WHEEL_RADIUS, WHEEL_WIDTH, wheel_run_settings, wheel_travels
from ._solver import H_RATIO

__all__ = ["SOLVER_VERSION", "PlateRun", "WheelRun", "default_cache_dir", "plate_run",
           "wheel_run", "wheel_runs"]

# bump when the solver's physics or the scene set-up changes: cached runs then miss
# b: no vertical damping after settling; c: longer bin; d: non-dilatant plane-strain cone
# match and the paper-simulated clay presets; 2026-12-14a: friction stick cap on the predicted
# slip (`Config.stick_predictor`); 2026-12-18a: the series' forces are frame means (the body's
# impulses over each frame), not the frames' last steps; 2026-12-18b: the 3D contact penalty
# k = E·dx (was E: 1/dx times the 2D stiffness per unit area, unresolved in time); 2D unchanged;
# 2026-12-20a: the physics as 2026-12-18b; the 3D steady window smoothed over 0.5 m and at
# least 0.5 m long (`_results.STEADY_SMOOTH_TRAVEL`): summaries judged on the older 3D window
# (the 3D grid's first rows) carry the older version; 2026-12-20b: the physics as 2026-12-18b;
# the 3D step's passes over the neighbour lists go in blocks of 512 rows (`Config.row_block`):
# float64 bit for bit the same on the test scene, float32 to rounding (3e-8 m in 80 steps),
# so a 2026-12-20a run is not reproduced bit for bit

SOLVER_VERSION = "2026-12-20b"

_SERIES = ("t", "x", "sinkage", "drawbar_pull", "vertical_force", "torque", "omega")


@dataclasses.dataclass(frozen=True)
class WheelRun:
    """A finished single-wheel run (SI units, angles in degrees, forces for the wheel width).

    `summary`: sinkage_m, drawbar_pull_N, torque_Nm, vertical_force_N, theta_f_deg,
    theta_m_deg, theta_r_deg, steady, steady_from_s, particles, steps, wall_s (of the run
    itself, also when loaded from the cache), end_wall_displacement_m (largest displacement
    of the soil within r/2 of the far wall: should stay well below dx, else the bin is short).
    `travel_m`: the travel at speed [m] of this run (the first steady of a run left at the
    default travel, `wheel_run`), `shorter_travels` (where it is a rerun) the verdicts,
    means and costs (wall_s, particles, wall_particles, steps) of the shorter runs tried
    before it. `batch`: how many runs were advanced together
    (`wheel_runs`; 1 alone, absent in runs cached before batching existed).
    `rut_depth_m` (behind the wheel, on the mid-plane in 3D) and `berm_height_m` (the side
    berm, 3D; NaN in plane strain) of the last snapshot (`rut`); `steady_sinkage` (the
    paper's sinkage rule), `pull_trend_W_per_m` (over the averaging window),
    `heap_growth_ratio` (over the kept snapshots) and `steady` (all three within their limits,
    `steady_state`). `sinkage_se_m`, `drawbar_pull_se_N`, `torque_se_Nm`, `theta_f_se_deg`,
    `theta_m_se_deg`, `theta_r_se_deg`: the steady means' standard errors (`uncertainty`).
    `series`: per-frame arrays (`wheel_series`).
    `snapshots`: the last frames, each a dict with `positions` (N, 2) [m], `stress` (N, 4)
    [Pa] (σxx, σzz, σxz, σyy), `contact_force` (N, 2) [N/m] on the soil, `wheel_centre` (2,)
    [m], `t` [s]; in 3D (`params["dim"]` = 3) positions (N, 3), stress (N, 6) (σxx, σyy, σzz,
    σxy, σxz, σyz), contact_force (N, 3) [N], centre (3,), of the half y ≥ 0 against the
    symmetry plane. `params`: what the run was made from; `cached`: loaded from disk.
    """

    summary: dict
    series: dict
    snapshots: list
    params: dict
    radius: float
    spacing: float
    cached: bool = False

    @property
    def dim(self) -> int:
        return int(self.params.get("dim", 2))

    def _contact_plane(self, snap):
        """(positions (N, 2), contact forces per unit width (N, 2) [N/m], centre (2,)) of a
        snapshot in the wheel's plane (3D: across the tread, `wheel_plane_contact`)."""
        if self.dim == 2:
            return snap["positions"], snap["contact_force"], snap["wheel_centre"]
        from ._results import wheel_plane_contact

        return wheel_plane_contact(snap["positions"], snap["contact_force"],
                                   snap["wheel_centre"], 0.5 * self.params["width"])

    def section(self, k: int):
        """(positions (M, 2) [m], stress (M, 4) [Pa] as (σxx, σzz, σxz, σyy), centre (2,)) of
        snapshot `k` in the wheel's mid-plane: the whole state in 2D, in 3D the first layer
        of particles beside the symmetry plane (|y| < dx), the longitudinal section the
        paper's stress contours show."""
        snap = self.snapshots[k]
        if self.dim == 2:
            return snap["positions"], snap["stress"], snap["wheel_centre"]
        x, s = np.asarray(snap["positions"]), np.asarray(snap["stress"])
        mid = np.abs(x[:, 1]) < self.spacing
        return (x[mid][:, [0, 2]], s[mid][:, [0, 2, 4, 1]],
                np.asarray(snap["wheel_centre"])[[0, 2]])

    def _profiles(self):
        from ._results import rim_profile_from_forces

        return [rim_profile_from_forces(*self._contact_plane(s), self.radius, self.spacing)
                for s in self.snapshots]

    def angles(self, *, threshold: float = 0.02):
        """(θf, θm, θr) [deg] of the snapshots, per frame and averaged (`frame_mean_angles`;
        3D: from the contact stresses averaged across the tread)."""
        from ._results import frame_mean_angles

        return frame_mean_angles(self._profiles(), threshold=threshold)

    def uncertainty(self, *, threshold: float = 0.02) -> dict:
        """Standard errors of the steady means (`mean_standard_error`: the frames' scatter,
        serial correlation included): `sinkage_se_m`, `drawbar_pull_se_N`, `torque_se_Nm`
        over the frames the steady means average (from `steady_from_s` on), and
        `theta_f_se_deg`, `theta_m_se_deg`, `theta_r_se_deg` over the snapshots' per-frame
        angles (`frame_angles`). The uncertainty of this run as one virtual measurement;
        what another run of the same condition would differ by is of the same order
        (benchmarks/results/wheel3d_grid.md)."""
        from ._results import frame_angles, mean_standard_error

        t = np.asarray(self.series["t"])
        i0 = int(np.searchsorted(t, self.summary["steady_from_s"] - 1e-9))
        out = {f"{k}_se_{unit}": mean_standard_error(np.asarray(self.series[k])[i0:])
               for k, unit in (("sinkage", "m"), ("drawbar_pull", "N"), ("torque", "Nm"))}
        per = (frame_angles(self._profiles(), threshold=threshold) if self.snapshots
               else np.full((0, 3), math.nan))
        out.update({f"theta_{a}_se_deg": mean_standard_error(per[:, i])
                    for i, a in enumerate("fmr")})
        return out

    def image(self, k: int, settings=None):
        """Stress-contour image (RGBA uint8) of snapshot `k` in the paper's visual language:
        radial stress σrr, `diffterra.vision.render_stress_image` with `settings`
        (`RenderSettings`, default 500 px/m, jet, 12 levels)."""
        from .. import vision

        x, stress, centre = self.section(k)
        centre = tuple(centre)
        values = vision.stress_measure(stress, "radial", positions=x, wheel_centre=centre)
        image, _ = vision.render_stress_image(x, values, centre, self.radius, self.spacing,
                                              settings)
        return image

    def image_angles(self, settings=None, render=None) -> list:
        """The image path on every snapshot: `contact_angles_from_image(self.image(k, render),
        settings)` per frame (`ImageAngles`, invalid frames included with their reason)."""
        from .. import vision

        return [vision.contact_angles_from_image(self.image(k, render), settings)
                for k in range(len(self.snapshots))]

    def rut(self, k: int = -1) -> dict:
        """Rut depth behind and bow wave ahead of the wheel [m] (and the heap's area [m²])
        in snapshot `k` (default the last; `rut_and_bow_wave` on the mid-plane section,
        against the undisturbed surface at the bin depth; the rut is read only over soil the
        wheel has driven over, from its centre at the end of the ω ramp on), and
        `bow_wave_volume_m3`, the heap's volume for the whole wheel. 3D adds the
        rut's cross-section (`rut_cross_section`: `y_m`, `height_m`, the mid-plane
        `rut_depth_m`, which replaces the section's, and `berm_height_m`); 2D has
        `berm_height_m` NaN."""
        from ._results import rut_and_bow_wave, rut_cross_section
        from ._scenes import WHEEL_SETTLE_S

        x_drive = float(np.interp(WHEEL_SETTLE_S + _ramp(self.params),
                                  np.asarray(self.series["t"]), np.asarray(self.series["x"])))
        x, _, centre = self.section(k)
        out = rut_and_bow_wave(x, centre, self.radius, self.params["depth"], self.spacing,
                               x_from=x_drive)
        out["berm_height_m"] = math.nan
        # the heap's volume for the whole wheel [m³]: 2D its area times the width
        out["bow_wave_volume_m3"] = out["bow_wave_area_m2"] * self.params["width"]
        if self.dim == 3:
            snap = self.snapshots[k]
            out.update(rut_cross_section(snap["positions"], snap["wheel_centre"],
                                         self.radius, self.params["depth"], self.spacing,
                                         x_from=x_drive))
            p, xc = np.asarray(snap["positions"]), float(snap["wheel_centre"][0])
            ahead = ((p[:, 0] >= xc) & (p[:, 0] <= xc + 3.0 * self.radius)
                     & (p[:, 2] > self.params["depth"]))
            out["bow_wave_volume_m3"] = 2.0 * float(ahead.sum()) * self.spacing**3  # both halves
        return out

    def steadiness(self, sinkage_steady: bool) -> dict:
        """The steady verdict (`steady_state`) from the sinkage rule's `sinkage_steady`, the
        frame-mean pull over the averaging window (the frames from `steady_from_s` on, which
        the steady means average; at least the kept snapshots' frames) and the heap ahead in
        each snapshot."""
        from ._results import steady_state

        k = len(self.snapshots)
        xs = [float(s["wheel_centre"][0]) for s in self.snapshots]
        heap = [self.rut(i)["bow_wave_volume_m3"] for i in range(k)]
        t = np.asarray(self.series["t"])
        i0 = min(int(np.searchsorted(t, self.summary["steady_from_s"] - 1e-9)), len(t) - k)
        x = np.asarray(self.series["x"])[i0:]
        pull = np.asarray(self.series["drawbar_pull"])[i0:]
        return steady_state(sinkage_steady, x, pull, xs, heap, self.params["load"],
                            self.summary["sinkage_m"] * self.params["width"])

    def stress_profile(self, k: int):
        """Rim profile of snapshot `k` from the soil's own stresses next to the rim
        (`rim_stress_profile`), the field the snapshot images show."""
        from ._rim import rim_stress_profile

        x, stress, centre = self.section(k)
        return rim_stress_profile(x, stress, centre, self.radius, self.spacing)

    def stress_angles(self, k: int, levels: int = 12):
        """(θf, θm, θr) [deg] of snapshot `k` read from the soil's own radial stress next to
        the rim (`stress_profile`) with the image's levels: the arc above the lowest of
        `levels` colour bands, θm the centroid of the top band (`theta_m_rule="top_band"`) —
        the direct counterpart of the image's B. Only θm is matched to the image: the shell's
        particles reach 0.75 dx off the rim, so θf / θr read soil that does not touch it
        (benchmarks/results/frames.md)."""
        from ._rim import contact_angles_from_rim

        return contact_angles_from_rim(self.stress_profile(k), threshold=1.0 / levels,
                                       theta_m_rule="top_band")

    def profile(self, k: int | None = None):
        """Rim contact profile of snapshot `k`, or the mean over all snapshots (None)."""
        from ._results import mean_profile, rim_profile_from_forces

        snaps = self.snapshots if k is None else [self.snapshots[k]]
        return mean_profile([rim_profile_from_forces(*self._contact_plane(s), self.radius,
                                                     self.spacing) for s in snaps])


def default_cache_dir() -> str:
    """`$DIFFTERRA_CACHE/sph`, else `~/.cache/diffterra/sph`."""
    root = os.environ.get("DIFFTERRA_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "diffterra")
    return os.path.join(root, "sph")


def _cache_path(cache_dir, kind, params):
    """`cache_dir/kind-<hash of params>.npz`, or None without a cache."""
    if cache_dir is None:
        return None
    key = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    return os.path.join(cache_dir, f"{kind}-{key}.npz")


def _write_npz(path, meta, arrays):
    """Write atomically (temporary name, then rename): an interrupted run leaves no half file."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, meta=np.asarray(json.dumps(meta)), **arrays)
    os.replace(tmp, path)


def _soil_values(sp: SPHSoil, dim: int = 2) -> dict:
    """The soil's values that a run of dimension `dim` uses (its cache key's soil part)."""
    values = {f.name: float(getattr(sp, f.name)) for f in dataclasses.fields(sp)}
    if not values["cap_pressure"] > 0:      # no cap: the fields are unused
        values.pop("cap_pressure")
        values.pop("compression_index")
    if dim == 2:                            # the plane-strain cone does not depend on Kt
        values.pop("flow_stress_ratio")
    return values


def _wheel_size(wheel, radius, width) -> tuple[float, float]:
    """(radius, width) [m] of a `diffterra.Wheel` where one is given (with `radius`/`width`
    left at their defaults), else the two numbers."""
    if wheel is None:
        return radius, width
    defaults = wheel_run.__kwdefaults__
    if (radius, width) != (defaults["radius"], defaults["width"]):
        raise ValueError("give either wheel= (a diffterra.Wheel) or radius=/width=, not both")
    return float(wheel.radius), float(wheel.width)


def _soil_of(soil) -> tuple[str, SPHSoil]:
    if isinstance(soil, str):
        if soil not in SPH_SOILS:
            raise ValueError(f"unknown SPH soil {soil!r}: use one of {sorted(SPH_SOILS)}")
        return soil, SPH_SOILS[soil]
    return "custom", soil


#: the bin's soil ahead [radii] of the runs made before `ahead` was a parameter (2.5 radii in
#: 2D and 3D): an `ahead` of that many radii stays out of the cache key, any other enters it
#: (so does the 3D default, `WHEEL_BIN_AHEAD_RADII[3]`: 1.5 radii)
KEYLESS_AHEAD_RADII = 2.5


def _wheel_params(name, sp, load, slip, spacing, speed, travel, depth, cfl, radius, width,
                  frames, snapshots, float32, ramp=None, dim=2, breadth=None,
                  side_walls=None, mass_scale=1.0, h_ratio=H_RATIO, ahead=None):
    from ._scenes import (
        WHEEL_BIN_AHEAD_RADII,
        WHEEL_BIN_BREADTH,
        WHEEL_BIN_DEPTH,
        WHEEL_RAMP_S,
        SideWalls,
        whole_rows,
    )

    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 (plane strain) or 3, got {dim}")
    depth = whole_rows(WHEEL_BIN_DEPTH[dim] if depth is None else depth, spacing)
    # the ω ramp [s] enters the key only where it is not the default, so that the runs made
    # before it was a parameter keep their keys; so do the 3D keys
    extra = {} if ramp is None or float(ramp) == WHEEL_RAMP_S else {"ramp": float(ramp)}
    if dim == 3:   # half the bin against the symmetry plane at the wheel's mid-plane
        extra.update(dim=3, symmetry=True,
                     breadth=float(WHEEL_BIN_BREADTH if breadth is None else breadth))
        walls = SideWalls.DUMMY if side_walls is None else SideWalls(side_walls)
        if walls is not SideWalls.DUMMY:    # in the key only where not the (older) default
            extra["side_walls"] = walls.value
        if not float(mass_scale) >= 1.0:
            raise ValueError(f"mass_scale must be ≥ 1, got {mass_scale}")
        if float(mass_scale) != 1.0:        # likewise
            extra["mass_scale"] = float(mass_scale)
    if not 1.0 <= float(h_ratio) <= 2.0:
        raise ValueError(f"h_ratio (h / dx) must be in [1, 2], got {h_ratio}")
    if float(h_ratio) != H_RATIO:           # in the key only where not the default
        extra["h_ratio"] = float(h_ratio)
    if ahead is not None:
        if not float(ahead) > float(radius):
            raise ValueError(f"ahead must exceed the wheel radius {radius} m (the rim would "
                             f"reach the end wall), got {ahead}")
    else:
        ahead = WHEEL_BIN_AHEAD_RADII[dim] * float(radius)
    if float(ahead) != KEYLESS_AHEAD_RADII * float(radius):   # likewise
        extra["ahead"] = float(ahead)
    if dim == 2 and (breadth is not None or side_walls is not None
                     or float(mass_scale) != 1.0):
        raise ValueError("breadth, side_walls and mass_scale are the 3D scene's; a "
                         "plane-strain run has none")
    return dict(soil=name, soil_values=_soil_values(sp, dim), **extra,
                load=float(load), slip=float(slip), spacing=float(spacing),
                speed=float(speed), travel=float(travel), depth=float(depth),
                cfl=float(cfl), radius=float(radius), width=float(width),
                frames=int(frames), snapshots=int(snapshots), float32=bool(float32),
                version=SOLVER_VERSION)


def _wheel_scene(sp, params):
    import jax
    import jax.numpy as jnp

    from . import _scenes

    if not params["float32"] and not jax.config.jax_enable_x64:
        raise RuntimeError("float64 SPH runs need jax_enable_x64 (jax.config.update("
                           "'jax_enable_x64', True)) before any JAX array is made, or "
                           "float32=True")
    load, slip = params["load"], params["slip"]
    if not 0 <= slip < 1:
        raise ValueError(f"slip must be in [0, 1) for a driven wheel, got {slip}")
    if not load > 0:
        raise ValueError(f"load must be positive [N], got {load}")
    kw = dict(radius=params["radius"], width=params["width"], load=load, slip=slip,
              speed=params["speed"], spacing=params["spacing"], travel=params["travel"],
              depth=params["depth"], cfl=params["cfl"], ramp=_ramp(params),
              dtype=jnp.float32 if params["float32"] else jnp.float64,
              h_ratio=params.get("h_ratio", H_RATIO),
              ahead=params.get("ahead", KEYLESS_AHEAD_RADII * params["radius"]))
    if params.get("dim", 2) == 3:
        return _scenes.wheel_test_3d(sp, breadth=params["breadth"], symmetry=True,
                                     side_walls=params.get("side_walls", "dummy"),
                                     mass_scale=params.get("mass_scale", 1.0), **kw)
    return _scenes.wheel_test(sp, **kw)


def _ramp(params) -> float:
    """The ω ramp [s] of a wheel run's parameters (the default where the key has none)."""
    from ._scenes import WHEEL_RAMP_S

    return float(params.get("ramp", WHEEL_RAMP_S))


def _finish_wheel(scene, state, series, params, wall_s, path, batch=1) -> WheelRun:
    """Post-process a finished wheel scene into a `WheelRun` (and cache it at `path`)."""
    from . import _results

    states = series.pop("states")[-max(1, params["snapshots"]):]
    res = _results.wheel_result(scene, series, states)
    ns = scene.cfg.n_soil
    snaps = [{"positions": np.asarray(s.x[:ns], dtype=float),
              "stress": np.asarray(s.sigma[:ns], dtype=float),
              "contact_force": _results.contact_forces(s, scene.cfg, scene.soil),
              "wheel_centre": np.asarray(s.body.centre, dtype=float),
              "t": float(s.t)} for s in states]
    summary = res.summary()
    # trust check: soil next to the end wall should not have been pushed by the bow wave
    radius = params["radius"]
    x0, x1 = np.asarray(scene.state.x[:ns], float), np.asarray(state.x[:ns], float)
    far = x0[:, 0] > x0[:, 0].max() - 0.5 * radius
    summary["end_wall_displacement_m"] = float(np.abs(x1[far] - x0[far]).max())
    summary.update(steady_from_s=res.steady_from_s, particles=ns,
                   wall_particles=scene.cfg.n_wall, steps=int(state.steps), wall_s=wall_s,
                   batch=int(batch))
    run = WheelRun(summary, {k: np.asarray(res.series[k]) for k in _SERIES}, snaps, params,
                   float(radius), float(params["spacing"]))
    _read_outs(run)
    if path is not None:
        _save(path, run)
    return run


def wheel_run(soil="clay-w20", *, load: float = 5000.0, slip: float = 0.2,
              spacing: float | None = None, speed: float | None = None,
              travel: float | None = None, depth: float | None = None,
              cfl: float | None = None, radius: float = WHEEL_RADIUS, width: float = WHEEL_WIDTH,
              frames: int | None = None, snapshots: int | None = None,
              float32: bool = False, ramp: float | None = None, cache_dir: str | None = None,
              progress: bool = False, dim: int = 2, breadth: float | None = None,
              side_walls=None, wheel=None, mass_scale: float | None = None,
              h_ratio: float = H_RATIO, ahead: float | None = None,
              max_travel: float | None = None) -> WheelRun:
    """Run (or load from `cache_dir`) one single-wheel test; see `wheel_test` (2D) and
    `wheel_test_3d` (3D) for the scene.

    `soil`: a preset name of `SPH_SOILS` or an `SPHSoil`; `load` [N], `slip` [-] (eq. 2),
    `spacing` dx [m], `speed` [m/s], `travel` [m], `depth` [m] (default `WHEEL_BIN_DEPTH`:
    0.4 in 2D, the paper's 0.3 in 3D), `cfl` [-] (the time step's safety factor), `radius`,
    `width` [m]; `frames` output frames, of which the last `snapshots` are kept (and averaged
    for the contact angles); spacing, speed, travel, frames, snapshots, mass_scale and cfl
    left None take the dimension's `WHEEL_RUN_DEFAULTS` (2D: dx 20 mm, 0.5 m/s, 0.8 m, 40
    frames, 8 kept, CFL 0.2; 3D: the 3D grid's dx 30 mm, 0.222 m/s, 1.5 m, 60 frames, 16
    kept, CFL 0.3, each soil's mass scaling `sph.wheel_mass_scale`: × 8 on the 20 % clay,
    × 12 on the 15 %). float64 unless `float32`. `ramp` [s]: the time over which ω
    (and with it the forward speed) rises from 0 to its target after settling (None: the
    scene default `WHEEL_RAMP_S`, 0.15 s; the paper ramps ω "over a designated period" it
    does not state).
    Travel until steady: a run that is not steady (`steady_state`) after `travel` is run
    again with `WHEEL_TRAVEL_STEP` (0.5 m) more travel, frames in proportion, until it is
    steady or has travelled `max_travel` [m] (`wheel_travels`); the run returned is the first
    steady one, else the longest (`summary["travel_m"]` says which; the shorter ones stay in
    the cache). `max_travel` None: the dimension's default (3D 2.5 m, 2D no extension) where
    `travel` is None, else `travel` (a given travel is kept).
    `dim`: 2 (plane strain) or 3 (half the bin, `breadth` [m] across in all, default the
    paper's 0.57, against a symmetry plane at the wheel's mid-plane; forces of the whole
    wheel); `side_walls`: the 3D bin's (`SideWalls`, default `SideWalls.DUMMY`);
    `mass_scale` (3D, ≥ 1): the soil's and the wheel's inertia × mass_scale with their
    weights kept (`sph.mass_scaled`: √mass_scale fewer steps; None: the soil's,
    `sph.wheel_mass_scale`). `h_ratio`: the kernel's
    smoothing length h / dx (default 1.3; the time step stays that of h = 1.3 dx, so a
    smaller h changes the neighbour sums only). `ahead` [m]: the bin's soil ahead of the
    wheel centre's last position (default `WHEEL_BIN_AHEAD_RADII[dim]` radii: 2.5 in 2D,
    1.5 in 3D; `sph.wheel_bin_length`).
    `wheel`: a `diffterra.Wheel` (the Bekker–Wong model's) in place of `radius` and `width`.
    """
    radius, width = _wheel_size(wheel, radius, width)
    return wheel_runs(soil, [(load, slip)], spacing=spacing, speed=speed, travel=travel,
                      depth=depth, cfl=cfl, radius=radius, width=width, frames=frames,
                      snapshots=snapshots, float32=float32, ramp=ramp, cache_dir=cache_dir,
                      progress=progress, batch=False, dim=dim, breadth=breadth,
                      side_walls=side_walls, mass_scale=mass_scale, h_ratio=h_ratio,
                      ahead=ahead, max_travel=max_travel)[0]


def wheel_runs(soil="clay-w20", conditions=((5000.0, 0.2),), *,
               spacing: float | None = None, speed: float | None = None,
               travel: float | None = None, depth: float | None = None,
               cfl: float | None = None, radius: float = WHEEL_RADIUS,
               width: float = WHEEL_WIDTH, frames: int | None = None,
               snapshots: int | None = None, float32: bool = False,
               ramp: float | None = None, cache_dir: str | None = None,
               progress: bool = False, batch: bool | None = None, dim: int = 2,
               breadth: float | None = None, side_walls=None, wheel=None,
               mass_scale: float | None = None, h_ratio: float = H_RATIO,
               ahead: float | None = None, max_travel: float | None = None) -> list:
    """Several single-wheel tests, `conditions` a sequence of (load [N], slip [-]); the other
    arguments as `wheel_run` (travel until steady included: the runs not steady after one
    travel go on to the next together). Returns the `WheelRun`s in the order of `conditions`.

    Runs found in `cache_dir` load; with `batch` the others go through one batched call
    (`run_batch`: one vmapped rollout, split over the devices when there are several) where
    their scenes share a configuration (slips ≤ 0.5: the paper's grid), the rest one at a time.
    `batch=None` (default) batches on an accelerator and runs one at a time on CPU, where the
    batch measured slower (benchmarks/studies/bench_sweep.py: 8 runs of the quick grid on 2 cores,
    batched 1.4× and sharded over two host devices 1.1× the one-at-a-time time).
    A batched run reports `wall_s` as the batch's wall time divided by its size and `batch`
    (the number of runs advanced together). Same physics as `wheel_run`, cached under the
    same key (tests/test_sph.py compares the two).
    """
    radius, width = _wheel_size(wheel, radius, width)
    name, sp = _soil_of(soil)
    settings = wheel_run_settings(dim, sp, spacing=spacing, speed=speed, travel=travel,
                                  frames=frames, snapshots=snapshots, mass_scale=mass_scale,
                                  max_travel=max_travel, cfl=cfl)
    if ramp is not None and not ramp > 0:
        raise ValueError(f"ramp must be positive [s], got {ramp}")
    if batch is None:
        import jax

        batch = jax.default_backend() != "cpu"
    conditions = [(float(w), float(s)) for w, s in conditions]
    runs = [None] * len(conditions)
    pending = list(range(len(conditions)))
    stages = wheel_travels(settings["travel"], settings["max_travel"], settings["frames"])
    for k, (travel_k, frames_k) in enumerate(stages):
        if k > 0 and progress:
            import sys

            sys.stderr.write(f"{len(pending)} run(s) not steady after "
                             f"{stages[k - 1][0]:g} m of travel: running again with "
                             f"{travel_k:g} m\n")
        params = [_wheel_params(name, sp, *conditions[i], settings["spacing"],
                                settings["speed"], travel_k, depth, settings["cfl"], radius,
                                width, frames_k, settings["snapshots"], float32, ramp, dim,
                                breadth,
                                side_walls, settings["mass_scale"], h_ratio, ahead)
                  for i in pending]
        for i, run in zip(pending, _wheel_runs_of(sp, params, cache_dir, progress, batch)):
            if runs[i] is not None:   # the shorter runs' verdicts and means, for the record
                run.summary["shorter_travels"] = [
                    *runs[i].summary.get("shorter_travels", []),
                    {key: runs[i].summary.get(key) for key in _SHORTER_KEYS}]
            runs[i] = run
        pending = [i for i in pending if not runs[i].summary["steady"]]
        if not pending:
            break
    return runs


#: what a run's summary keeps of each shorter run tried before it (`shorter_travels`)
_SHORTER_KEYS = ("travel_m", "steady", "steady_sinkage", "pull_trend_W_per_m",
                 "heap_growth_ratio", "sinkage_m", "drawbar_pull_N", "torque_Nm", "wall_s",
                 "particles", "wall_particles", "steps")


def _wheel_runs_of(sp, params, cache_dir, progress, batch) -> list:
    """The `WheelRun`s of the wheel runs' `params` (`_wheel_params`), in order: loaded from
    `cache_dir` where there, else run (batched where `batch` and their scenes share a
    configuration) and cached."""
    from . import _rollout

    runs, todo = [None] * len(params), []
    for i, p in enumerate(params):
        path = _cache_path(cache_dir, "wheel", p)
        if path is not None and os.path.exists(path):
            runs[i] = _load(path, p)
        else:
            todo.append((i, p, path))
    groups = {}
    for item in todo:
        scene = _wheel_scene(sp, item[1])
        groups.setdefault(scene.cfg if batch else len(groups), []).append((item, scene))
    for members in groups.values():
        t0 = time.perf_counter()
        scenes = [scene for _, scene in members]
        frames, snapshots = members[0][0][1]["frames"], members[0][0][1]["snapshots"]
        if len(scenes) == 1:
            out = [_rollout.run(scenes[0], scenes[0].meta["duration"], frames=frames,
                                progress=progress, keep_states=True)]
        else:
            labels = [f"load {p['load']:g} N, slip {p['slip']:g}" for (_, p, _), _ in members]
            out = _rollout.run_batch(scenes, scenes[0].meta["duration"], frames=frames,
                                    progress=progress, keep_last=max(1, snapshots),
                                    labels=labels)
        wall = (time.perf_counter() - t0) / len(scenes)
        for ((i, p, path), scene), (state, series) in zip(members, out):
            runs[i] = _finish_wheel(scene, state, series, p, wall, path, len(scenes))
    return runs


def _save(path, run: WheelRun):
    arrays = {f"series_{k}": v for k, v in run.series.items()}
    for i, s in enumerate(run.snapshots):
        for k, v in s.items():
            arrays[f"snap{i}_{k}"] = np.asarray(v)
    meta = {"summary": run.summary, "params": run.params, "radius": run.radius,
            "spacing": run.spacing, "snapshots": len(run.snapshots)}
    _write_npz(path, meta, arrays)


def _load(path, params) -> WheelRun:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        series = {k: z[f"series_{k}"] for k in _SERIES}
        snaps = []
        for i in range(meta["snapshots"]):
            snap = {k: z[f"snap{i}_{k}"] for k in ("positions", "stress", "contact_force",
                                                    "wheel_centre")}
            snap["t"] = float(z[f"snap{i}_t"])
            snaps.append(snap)
    summary = {k: (math.nan if v is None else v) for k, v in meta["summary"].items()}
    run = WheelRun(summary, series, snaps, params, meta["radius"], meta["spacing"],
                   cached=True)
    # post-processing is not part of the cached physics: the steady window, the steady means
    # and the angles follow the current rules
    from . import _results, _scenes

    mean, steady, steady_from = _results.steady_means(
        series, _scenes.WHEEL_SETTLE_S + _ramp(params), int(params.get("dim", 2)))
    summary.update(sinkage_m=mean["sinkage"], drawbar_pull_N=mean["drawbar_pull"],
                   torque_Nm=mean["torque"], vertical_force_N=mean["vertical_force"],
                   steady=steady, steady_from_s=steady_from)
    summary.update(zip(("theta_f_deg", "theta_m_deg", "theta_r_deg"), run.angles()))
    _read_outs(run)
    return run


def _read_outs(run: WheelRun) -> None:
    """Add the run's travel at speed (`travel_m` [m]), the rut read-outs of the last snapshot
    (`WheelRun.rut`), the steady verdict (`WheelRun.steadiness`: `steady_sinkage` the
    paper's sinkage rule, `steady` with the pull and heap trends as well) and the steady
    means' standard errors (`WheelRun.uncertainty`) to the run's summary."""
    run.summary["travel_m"] = float(run.params["travel"])
    if run.snapshots:
        rut = run.rut()
        run.summary.update(rut_depth_m=rut["rut_depth_m"], berm_height_m=rut["berm_height_m"])
        sinkage_rule = bool(run.summary["steady"])
        run.summary.update(run.steadiness(sinkage_rule), steady_sinkage=sinkage_rule)
    run.summary.update(run.uncertainty())


@dataclasses.dataclass(frozen=True)
class PlateRun:
    """A finished strip-plate run (SI units): the pressure–sinkage curve, `sinkage` [m] below
    the undisturbed surface and `pressure` [Pa] (vertical force over the plate width) per
    frame, and its Bekker fit p = k zⁿ (paper eq. 1 for one width: `k` [Pa/mⁿ], `n` [-], `r2`
    the R² in log–log space; points past one particle spacing of seating).

    `plate_width` [m], `max_sinkage` [m] reached, `particles` (soil), `steps`, `wall_s` (of
    the run itself, also when loaded from the cache), `params` (the cache key: soil, settings,
    solver version), `cached`. `summary`: the scalar figures as a JSON-ready dict with units
    in the names (the CLI's record)."""

    plate_width: float
    sinkage: np.ndarray
    pressure: np.ndarray
    k: float
    n: float
    r2: float
    max_sinkage: float
    particles: int
    steps: int
    wall_s: float
    params: dict
    cached: bool

    @property
    def summary(self) -> dict:
        return {"plate_width_m": self.plate_width, "k_Pa_per_m_n": self.k, "n": self.n,
                "r2": self.r2, "max_sinkage_m": self.max_sinkage, "particles": self.particles,
                "steps": self.steps, "wall_s": self.wall_s}

    @classmethod
    def _of(cls, meta: dict, sinkage, pressure, cached: bool) -> PlateRun:
        """From the cache's record (`summary` keys and `params`) and the curve."""
        return cls(plate_width=float(meta["plate_width_m"]), sinkage=np.asarray(sinkage),
                   pressure=np.asarray(pressure), k=float(meta["k_Pa_per_m_n"]),
                   n=float(meta["n"]), r2=float(meta["r2"]),
                   max_sinkage=float(meta["max_sinkage_m"]), particles=int(meta["particles"]),
                   steps=int(meta["steps"]), wall_s=float(meta["wall_s"]),
                   params=meta["params"], cached=cached)


def plate_run(soil="clay-w20", *, plate_width: float = 0.1, spacing: float = 0.01,
              rate: float = 0.05, max_sinkage: float = 0.05, cfl: float = 0.2,
              frames: int = 30, float32: bool = False, cache_dir: str | None = None,
              progress: bool = False) -> PlateRun:
    """Run (or load from `cache_dir`) one strip-plate test (`plate_test`) of `plate_width`
    [m] pressed at `rate` [m/s] to `max_sinkage` [m], particle spacing `spacing` [m]: a
    `PlateRun` (the pressure–sinkage curve and its Bekker fit, `plate_curve`)."""
    name, sp = _soil_of(soil)
    params = dict(kind="plate", soil=name,
                  soil_values=_soil_values(sp),
                  plate_width=float(plate_width), spacing=float(spacing), rate=float(rate),
                  max_sinkage=float(max_sinkage), cfl=float(cfl), frames=int(frames),
                  float32=bool(float32), version=SOLVER_VERSION)
    from ._scenes import plate_bin, whole_rows

    # bins that are not whole rows of dx get rounded (`whole_rows`): key them by the bin used
    nominal = plate_bin(plate_width, max_sinkage)
    snapped = tuple(whole_rows(e, spacing) for e in nominal)
    if snapped != nominal:
        params["bin_m"] = list(snapped)
    path = _cache_path(cache_dir, "plate", params)
    if path is not None and os.path.exists(path):
        with np.load(path) as z:
            return PlateRun._of(json.loads(str(z["meta"])), z["sinkage"], z["pressure"], True)

    import jax
    import jax.numpy as jnp

    from . import _results, _rollout, _scenes

    if not float32 and not jax.config.jax_enable_x64:
        raise RuntimeError("float64 SPH runs need jax_enable_x64, or float32=True")
    t0 = time.perf_counter()
    scene = _scenes.plate_test(sp, plate_width=plate_width, rate=rate, max_sinkage=max_sinkage,
                               spacing=spacing, cfl=cfl,
                               dtype=jnp.float32 if float32 else jnp.float64)
    state, series = _rollout.run(scene, scene.meta["duration"], frames=frames,
                                 progress=progress)
    curve = _results.plate_curve(scene, series)
    meta = {k: v for k, v in curve.items() if k not in ("sinkage", "pressure")}
    meta.update(particles=scene.cfg.n_soil, steps=int(state.steps),
                wall_s=time.perf_counter() - t0, params=params)
    if path is not None:
        _write_npz(path, meta, {"sinkage": curve["sinkage"], "pressure": curve["pressure"]})
    return PlateRun._of(meta, curve["sinkage"], curve["pressure"], False)
