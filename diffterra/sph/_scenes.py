"""Scenes of the virtual test rig: geostatic soil bin (2D, 3D), granular column collapse, rigid
strip plate (pressure–sinkage) and rigid wheel (single-wheel test, 2D plane strain and 3D
against a symmetry plane). A scene models only what it needs: a bin just long and deep
enough, walls of dummy particles. The scene defaults (wheel settling, ω ramp, bin breadth and
depth) are the `WHEEL_*` constants here.

Each scene returns a `Scene` (static `Config`, initial `State`, the soil, and the scene's
metadata); `_rollout.run(scene, ...)` advances it.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._material import SPHSoil
from ._solver import (
    H_RATIO,
    Body,
    Config,
    RigidWheel,
    State,
    StripPlate,
    lattice_grad_scale,
)

__all__ = ["Scene", "SideWalls", "column_collapse", "geostatic_bin", "geostatic_bin_3d",
           "plate_test", "time_step", "wheel_test", "wheel_test_3d"]


class SideWalls(enum.Enum):
    """How a 3D bin's side walls (y = ± breadth / 2) meet the soil.

    DUMMY: three rows of fixed dummy particles whose stress is extrapolated from the soil
    beside them (Adami et al. 2012) and whose velocity is zero: the wall holds the soil's
    shear stress (a rough wall). FREE_SLIP: a frictionless wall, the mirror images of the
    particles across it (`Config.slip_walls`): normal support only, the soil slides along it.
    The paper's box is "a rigid body with fully constrained boundary conditions" in contact
    with the SPH particles (its friction is not stated)."""

    DUMMY = "dummy"
    FREE_SLIP = "free-slip"


@dataclasses.dataclass(frozen=True)
class Scene:
    cfg: Config
    state: State
    soil: SPHSoil
    meta: dict


def p_wave_speed(soil: SPHSoil) -> float:
    """The soil's P-wave speed c_p = √((K + 4G/3)/ρ) [m/s] (`time_step`'s)."""
    e, nu, rho = float(soil.E), float(soil.poisson), float(soil.density)
    return math.sqrt(e * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / rho)


def time_step(soil: SPHSoil, spacing: float, h_ratio: float = H_RATIO, cfl: float = 0.2,
              speed: float = 0.0) -> float:
    """CFL time step [s]: cfl·h / (c_p + speed), c_p the P-wave speed √((K + 4G/3)/ρ)
    (Bui et al. 2008 use c = √(E/ρ) with a 0.1–0.2 factor; c_p is ≥ that)."""
    return cfl * h_ratio * spacing / (p_wave_speed(soil) + speed)


def _lattice_points(reach, dim, beyond_plane=False):
    """Points of the unit lattice within `reach` of a lattice point (itself included), or
    only those one row or more beyond the plane through it (`beyond_plane`, last axis)."""
    k = int(math.ceil(reach))
    g = np.arange(-k, k + 1)
    axes = np.meshgrid(*([g] * dim), indexing="ij")
    inside = sum(a * a for a in axes) <= reach * reach
    return int((inside & (axes[-1] >= 1)).sum() if beyond_plane else inside.sum())


def capacities(h_ratio=H_RATIO, skin=0.3, compacting=False, dim=2):
    """(capacity, cell_capacity) for a square (cubic) lattice: 1.3 × the lattice neighbours
    within the cutoff 2h + skin (compression and shear add a few), and 1.5 × the lattice
    particles in a run of three cells (`build_neighbours`; per cell 2 × before the runs, whose
    pooled counts vary less); for a `compacting` soil (compaction cap: the density under a
    wheel grows by tens of per cent, and a 5000 N wheel on `clay-w20-cap` overflowed 1.3×)
    1.7/1.3 times more. Overflow is detected and reported by the run either way. The
    capacities only size the padded lists: they are not part of a run's cache key."""
    reach = 2 * h_ratio + skin
    count = _lattice_points(reach, dim) - 1
    grow = 1.7 / 1.3 if compacting else 1.0
    return int(math.ceil(1.3 * grow * count)), int(math.ceil(1.5 * grow * 3 * reach**dim))


def wall_capacity(h_ratio=H_RATIO, skin=0.3, compacting=False):
    """Soil neighbours a 3D wall row lists at most (`Config.wall_capacity`): 1.3 × the
    lattice points within the cutoff 2h + skin one row or more beyond the wall's surface row
    (the soil's half-space; a row deeper in the wall or at an edge has fewer), 1.7/1.3 times
    more for a `compacting` soil, as `capacities`."""
    count = _lattice_points(2 * h_ratio + skin, 3, beyond_plane=True)
    grow = 1.7 / 1.3 if compacting else 1.0
    return int(math.ceil(1.3 * grow * count))


def _config(soil=None, **kwargs):
    h_ratio, skin = kwargs.get("h_ratio", H_RATIO), kwargs.get("skin", 0.3)
    dim = kwargs.get("dim", 2)
    if soil is not None:
        kwargs.setdefault("cap", float(soil.cap_pressure) > 0)
    cap, cell = capacities(h_ratio, skin, compacting=kwargs.get("cap", False), dim=dim)
    kwargs.setdefault("capacity", cap)
    kwargs.setdefault("cell_capacity", cell)
    kwargs.setdefault("grad_scale", lattice_grad_scale(h_ratio, dim))
    return Config(**kwargs)


def whole_rows(extent: float, dx: float) -> float:
    """`extent` [m] rounded to a whole number of lattice rows of spacing `dx` [m] (unchanged
    when it already is one, to a relative 1e-9), so that the particles of a bin fill it to its
    stated surface: a 0.4 m deep bin at dx 28 mm holds 14 rows (0.392 m), not 0.4 m."""
    n = max(1, int(round(extent / dx)))
    return float(extent) if abs(extent / dx - n) <= 1e-9 * n else n * float(dx)


def _lattice(x0, x1, z0, z1, dx):
    xs = np.arange(x0 + 0.5 * dx, x1 - 1e-9 * dx, dx)
    zs = np.arange(z0 + 0.5 * dx, z1 - 1e-9 * dx, dx)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    return np.stack([gx.ravel(), gz.ravel()], axis=1)


def _walls(length, depth, dx, layers, left=True, right=True, floor_length=None):
    """Dummy wall particles: a floor under [0, floor_length] and side walls to `depth`."""
    fl = length if floor_length is None else floor_length
    parts = [_lattice(-layers * dx if left else 0.0, fl + (layers * dx if right else 0.0),
                      -layers * dx, 0.0, dx)]
    if left:
        parts.append(_lattice(-layers * dx, 0.0, 0.0, depth, dx))
    if right:
        parts.append(_lattice(fl, fl + layers * dx, 0.0, depth, dx))
    return np.concatenate(parts)


def geostatic_stress(z, surface, soil: SPHSoil, k0=None):
    """(σxx, σzz, σxz, σyy) [Pa] at rest: σzz = −ρ g (surface − z), σxx = σyy = K0 σzz with
    K0 = ν/(1 − ν) (elastic at rest) unless given."""
    nu = float(soil.poisson)
    k0 = nu / (1 - nu) if k0 is None else k0
    szz = -float(soil.density) * 9.81 * np.maximum(surface - z, 0.0)
    return np.stack([k0 * szz, szz, np.zeros_like(szz), k0 * szz], axis=1)


def _no_body(dtype, dim=2):
    z = jnp.zeros((), dtype)
    return Body(centre=jnp.zeros(dim, dtype), velocity=jnp.zeros(dim, dtype), omega=z, load=z,
                mass=z + 1.0, damping=z, slip=z, omega_target=z, rate=z, t_start=z, t_ramp=z,
                force=jnp.zeros(dim, dtype), moment=z, impulse=jnp.zeros(dim, dtype),
                angular_impulse=z)


def _state(soil_x, wall_x, soil: SPHSoil, cfg: Config, body: Body, dtype, surface):
    """Initial state at rest: geostatic stress below `surface` [m] in the soil and in the walls
    (what the solver's extrapolation gives at rest: the first steps see no spurious jump)."""
    x_all = np.concatenate([soil_x, wall_x])
    sigma = geostatic_stress(x_all[:, 1], surface, soil)
    return _initial_state(x_all, sigma, soil, cfg, body, dtype)


def _initial_state(x_all, sigma, soil: SPHSoil, cfg: Config, body: Body, dtype):
    """State at rest at positions `x_all` (soil first, then walls) with stresses `sigma`."""
    from ._solver import build_neighbours

    x = jnp.asarray(x_all, dtype)
    sigma = jnp.asarray(sigma, dtype)
    n = x.shape[0]
    nbr, _ = build_neighbours(x, cfg)
    # the cap starts at the preconsolidation pressure, or at the geostatic pressure where
    # that is higher (the soil at rest is on or inside its cap)
    p0 = -(sigma[:, 0] + sigma[:, 1] + sigma[:, 3 if cfg.dim == 2 else 2]) / 3.0
    p_cap = jnp.maximum(jnp.asarray(float(soil.cap_pressure), dtype), p0)
    return State(x=x, v=jnp.zeros_like(x), sigma=sigma,
                 rho=jnp.full((n,), float(soil.density), dtype), nbr=nbr, x_ref=x,
                 t=jnp.zeros((), dtype), steps=jnp.zeros((), jnp.int32),
                 flags=jnp.zeros((), jnp.int32), body=body, p_cap=p_cap)


def _cast_soil(soil: SPHSoil, dtype):
    return jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), soil)


def _box_scene(soil, soil_x, wall_x, extent, surface, spacing, dtype, wall_layers, cfl, meta,
               config):
    """Scene of soil at rest in walls, no body: `extent` = (x_hi, z_hi) of the domain [m]."""
    pad = (wall_layers + 4) * spacing
    cfg = _config(soil, spacing=spacing, dt=time_step(soil, spacing, cfl=cfl), n_soil=len(soil_x),
                  n_wall=len(wall_x), domain=(-pad, extent[0] + pad, -pad, extent[1] + pad),
                  **config)
    state = _state(soil_x, wall_x, soil, cfg, _no_body(dtype), dtype, surface)
    return Scene(cfg, state, _cast_soil(soil, dtype), meta)


def geostatic_bin(soil: SPHSoil, *, width=0.4, depth=0.3, spacing=0.01, dtype=jnp.float64,
                  wall_layers=3, cfl=0.2, **config):
    """Soil at rest in a box (floor and two side walls), geostatic initial stress; `width` and
    `depth` rounded to whole rows of `spacing` (`whole_rows`)."""
    width, depth = whole_rows(width, spacing), whole_rows(depth, spacing)
    soil_x = _lattice(0.0, width, 0.0, depth, spacing)
    wall_x = _walls(width, depth + 2 * spacing, spacing, wall_layers)
    return _box_scene(soil, soil_x, wall_x, (width, depth), depth, spacing, dtype, wall_layers,
                      cfl, {"kind": "geostatic", "width": width, "depth": depth}, config)


def _box(lo, hi, dx):
    """Lattice points (M, d) at cell centres of spacing `dx` in the box [lo, hi] (per axis)."""
    axes = [np.arange(a + 0.5 * dx, b - 1e-9 * dx, dx) for a, b in zip(lo, hi)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def _walls_3d(length, y_lo, y_hi, depth, dx, layers, side_lo=True, side_hi=True):
    """Dummy wall particles of a 3D box [0, length] × [y_lo, y_hi] × [0, depth]: a floor
    under the box and its wall frame, and side walls of `layers` rows to `depth` (none at
    y = y_lo without `side_lo`, at y = y_hi without `side_hi`: a mirror plane there, the
    floor and end walls stop at it)."""
    t = layers * dx
    lo = y_lo - t if side_lo else y_lo
    hi = y_hi + t if side_hi else y_hi
    parts = [_box((-t, lo, -t), (length + t, hi, 0.0), dx),                       # floor
             _box((-t, lo, 0.0), (0.0, hi, depth), dx),                           # x = 0
             _box((length, lo, 0.0), (length + t, hi, depth), dx)]                # x = L
    if side_hi:
        parts.append(_box((0.0, y_hi, 0.0), (length, y_hi + t, depth), dx))      # y = y_hi
    if side_lo:
        parts.append(_box((0.0, y_lo - t, 0.0), (length, y_lo, depth), dx))      # y = y_lo
    return np.concatenate(parts)


def _geostatic_stress_3d(z, surface, soil: SPHSoil, gravity=9.81):
    """(σxx, σyy, σzz, σxy, σxz, σyz) [Pa] at rest: σzz = −ρ g (surface − z), σxx = σyy =
    K0 σzz with K0 = ν/(1 − ν); ρ g with the scene's gravity [m/s²] (the weight ρ g stays
    the soil's under mass scaling, `mass_scaled`)."""
    nu = float(soil.poisson)
    szz = -float(soil.density) * gravity * np.maximum(surface - z, 0.0)
    zero = np.zeros_like(szz)
    k0 = nu / (1 - nu)
    return np.stack([k0 * szz, k0 * szz, szz, zero, zero, zero], axis=1)


def _bin_3d(soil, length, half_breadth, depth, spacing, wall_layers, symmetry, headroom,
            body, dt, dtype, config, side_walls=SideWalls.DUMMY):
    """Soil box [0, length] × [−half_breadth, half_breadth] × [0, depth] [m] in its walls,
    geostatic: the whole box, or with `symmetry` its half y ≥ 0 against the symmetry plane
    y = 0 (`Config.symmetry`; the neighbour grid covers the mirror half); side walls as
    `side_walls` (`SideWalls`). Returns (cfg, state)."""
    side_walls = SideWalls(side_walls)
    slip = side_walls is SideWalls.FREE_SLIP
    y_lo = 0.0 if symmetry else -half_breadth
    soil_x = _box((0.0, y_lo, 0.0), (length, half_breadth, depth), spacing)
    wall_x = _walls_3d(length, y_lo, half_breadth, depth + 2 * spacing, spacing, wall_layers,
                       side_lo=not (symmetry or slip), side_hi=not slip)
    planes = (((half_breadth,) if symmetry else (-half_breadth, half_breadth)) if slip
              else ())
    pad = (wall_layers + 4) * spacing
    cfg = _config(soil, dim=3, symmetry=bool(symmetry), slip_walls=planes, spacing=spacing,
                  dt=dt,
                  n_soil=len(soil_x), n_wall=len(wall_x),
                  domain=(-pad, length + pad, -half_breadth - pad, half_breadth + pad, -pad,
                          depth + headroom + pad), **config)
    x_all = np.concatenate([soil_x, wall_x])
    sigma = _geostatic_stress_3d(x_all[:, 2], depth, soil, cfg.gravity)
    return cfg, _initial_state(x_all, sigma, soil, cfg, body, dtype)


def geostatic_bin_3d(soil: SPHSoil, *, length=0.2, breadth=0.2, depth=0.15, spacing=0.01,
                     symmetry=False, side_walls=SideWalls.DUMMY, dtype=jnp.float64,
                     wall_layers=3, cfl=0.2, **config):
    """Soil at rest in a 3D box (floor and four side walls) of `length` × `breadth` ×
    `depth` [m], centred on y = 0, geostatic initial stress (σxx = σyy = K0 σzz, K0 =
    ν/(1 − ν)); sizes rounded to whole rows of `spacing` (the breadth to an even number).
    With `symmetry` only the half y ≥ 0 is simulated, against the symmetry plane y = 0; side
    walls as `side_walls` (`SideWalls`). The 3D solver (`Config.dim = 3`) with the Abaqus
    cone of `cone_of(soil)`."""
    length, depth = whole_rows(length, spacing), whole_rows(depth, spacing)
    half = whole_rows(0.5 * breadth, spacing)
    cfg, state = _bin_3d(soil, length, half, depth, spacing, wall_layers, symmetry, 0.0,
                         _no_body(dtype, 3), time_step(soil, spacing, cfl=cfl), dtype,
                         config, side_walls)
    return Scene(cfg, state, _cast_soil(soil, dtype),
                 {"kind": "geostatic", "length": length, "breadth": 2 * half, "depth": depth,
                  "symmetry": bool(symmetry)})


def column_collapse(soil: SPHSoil, *, length=0.2, height=0.1, floor=0.6, spacing=0.005,
                    dtype=jnp.float64, wall_layers=3, cfl=0.2, **config):
    """Granular column collapse: a column L0 × H against a left wall, released at t = 0 on a
    floor of length `floor` (no right wall). Geostatic initial stress. `length` and `height`
    are rounded to whole rows of `spacing` (`whole_rows`)."""
    length, height = whole_rows(length, spacing), whole_rows(height, spacing)
    soil_x = _lattice(0.0, length, 0.0, height, spacing)
    wall_x = _walls(floor, height + 2 * spacing, spacing, wall_layers, right=False)
    return _box_scene(soil, soil_x, wall_x, (floor, height), height, spacing, dtype,
                      wall_layers, cfl, {"kind": "column", "length": length, "height": height},
                      config)


def plate_bin(plate_width: float, max_sinkage: float) -> tuple[float, float]:
    """Default strip-plate bin (width, depth) [m] before rounding to whole rows: 6 plate widths
    wide, 4 deep (at least 3 × the final sinkage)."""
    return 6 * plate_width, max(4 * plate_width, 3 * max_sinkage)


def plate_test(soil: SPHSoil, *, plate_width=0.1, rate=0.05, max_sinkage=0.05, spacing=0.01,
               bin_width=None, depth=None, settle=0.05, dtype=jnp.float64, wall_layers=3,
               cfl=0.2, **config):
    """Rigid strip plate of `plate_width` [m] pushed into the soil at `rate` [m/s] after a
    settling time `settle` [s], to `max_sinkage` [m]. Bin 6 plate widths wide and 4 deep by
    default (the stress bulb of a strip footing decays within ~2–3 widths)."""
    nominal = plate_bin(plate_width, max_sinkage)
    bw = whole_rows(nominal[0] if bin_width is None else bin_width, spacing)
    dd = whole_rows(nominal[1] if depth is None else depth, spacing)
    soil_x = _lattice(0.0, bw, 0.0, dd, spacing)
    wall_x = _walls(bw, dd + 2 * spacing, spacing, wall_layers)
    pad = (wall_layers + 4) * spacing
    half_h = 2 * spacing
    cfg_kwargs = dict(body=StripPlate(0.5 * plate_width, half_h), friction=0.0)
    cfg_kwargs.update(config)
    cfg = _config(soil, spacing=spacing, dt=time_step(soil, spacing, cfl=cfl, speed=rate),
                 n_soil=len(soil_x), n_wall=len(wall_x),
                 domain=(-pad, bw + pad, -pad, dd + 2 * half_h + pad + max_sinkage),
                 **cfg_kwargs)
    z = jnp.zeros((), dtype)
    body = Body(centre=jnp.array([0.5 * bw, dd + half_h], dtype), velocity=jnp.zeros(2, dtype),
                omega=z, load=z, mass=z + 1.0, damping=z, slip=z, omega_target=z,
                rate=z + rate, t_start=z + settle, t_ramp=z, force=jnp.zeros(2, dtype),
                moment=z, impulse=jnp.zeros(2, dtype), angular_impulse=z)
    state = _state(soil_x, wall_x, soil, cfg, body, dtype, dd)
    duration = settle + max_sinkage / rate
    return Scene(cfg, state, _cast_soil(soil, dtype),
                 {"kind": "plate", "plate_width": plate_width, "surface": dd, "rate": rate,
                  "settle": settle, "duration": duration, "half_height": half_h})


WHEEL_RADIUS = 0.4154   # wheel test: the paper's tire as a rigid wheel [m] (from its size
WHEEL_WIDTH = 0.285     # code LT285/70R17) and its width [m]; `presets.PAPER_WHEEL` too
WHEEL_SETTLE_S = 0.15   # wheel test: settling before the drive [s]
WHEEL_RAMP_S = 0.15     # ω ramp [s]
WHEEL_BIN_BREADTH = 0.57  # 3D wheel test: the soil bin's breadth [m] (the paper's 570 mm box)
WHEEL_BIN_DEPTH = {2: 0.4, 3: 0.3}  # soil bin depth [m]: 2D; 3D the paper's 300 mm box


@dataclasses.dataclass(frozen=True)
class WheelRunDefaults:
    """A wheel test's run settings where the caller gives none: particle spacing dx [m],
    forward speed [m/s], travel at speed [m], output frames, kept snapshots (the last
    frames, averaged for the contact angles), the 3D mass scaling (`sph.mass_scaled`, 1 in
    2D; None: the soil's own, `wheel_mass_scale` of `wave_speed`), `max_travel` [m], the
    longest travel a run left at the default travel goes to until it is steady
    (`wheel_travels`; = `travel` where runs do not extend), `cfl`, the time step's safety
    factor (`time_step`), and `wave_speed` [m/s], the P-wave speed the mass scaling slows
    each soil's to where `mass_scale` is None (None in 2D: no scaling)."""

    spacing: float
    speed: float
    travel: float
    frames: int
    snapshots: int
    mass_scale: float | None
    max_travel: float
    cfl: float
    wave_speed: float | None = None


#: `WheelRunDefaults` by dimension. 2D: the plane-strain rig's (fixed travel: on the 20 %
#: clay its runs were not steady at 1.6 m either, steady.md). 3D: the settings of the 3D grid
#: and the calibration's 3D plan (benchmarks/results/wheel3d_grid.md): dx 30 mm, the paper's
#: test speed 0.8 km/h (0.222 m/s: at 0.5 m/s the 3D wheel overshoots its sinkage after the
#: ω ramp, wheel3d_grid_dx30.md), 1.5 m of travel (the sinkage creeps to its plateau over the
#: first 0.5–0.6 m; 1.0 m left the pull trend undecided, wheel3d_mass_scale.md) in 60 frames
#: (27 mm each), angles over the last 16 (0.42 m); CFL 0.3 (0.69 of CFL 0.2's particle-steps
#: over the 16 conditions, mean changes sinkage +0.2 ± 0.4 %, pull −0.05 ± 0.09 % of W,
#: torque −0.2 ± 0.1 %, wheel3d_grid_cfl03_vs_cfl02.md) and each soil's mass scaling to a
#: P-wave speed of 25 m/s (`wheel_mass_scale`: × 8 on the 20 % clay, 0.70 of × 4's
#: particle-steps at CFL 0.3; sinkage −0.3 ± 0.3 %, pull −0.04 ± 0.07 % of W, torque +0.3 ±
#: 0.1 %, wheel3d_grid_m8_vs_cfl03.md; × 4 against × 1: sinkage −3 %, pull +0.5 % of W, torque
#: +0.5 % at 7000 N / 0.4, wheel3d_mass_scale.md; × 12 on the stiffer 15 % clay, the 20 %
#: clay's time step: 0.81 of × 8's particle-steps over its eight paper conditions, all steady,
#: sinkage −1.3 ± 0.4 %, pull +0.11 ± 0.10 % of W, torque +0.2 ± 0.2 %,
#: wheel3d_w15_m12_vs_grid.md); a run not steady after 1.5 m is rerun
#: with 2.0 and then 2.5 m (the 20 % clay at 7000 N / 0.2 at CFL 0.2 × 4: its heap still grew
#: at 1.5 m and had stopped at 2 m, wheel3d_grid_2m.md). The grids at CFL 0.2 × 4 and CFL 0.3
#: × 4: wheel3d_grid_cfl02.md, wheel3d_grid_cfl03.md
WHEEL_RUN_DEFAULTS = {2: WheelRunDefaults(spacing=0.02, speed=0.5, travel=0.8, frames=40,
                                          snapshots=8, mass_scale=1.0, max_travel=0.8,
                                          cfl=0.2),
                      3: WheelRunDefaults(spacing=0.03, speed=0.222, travel=1.5, frames=60,
                                          snapshots=16, mass_scale=None, max_travel=2.5,
                                          cfl=0.3, wave_speed=25.0)}


def wheel_mass_scale(soil: SPHSoil, wave_speed: float | None = None) -> float:
    """The mass scaling (`mass_scaled`) that slows `soil`'s P-wave speed to `wave_speed`
    [m/s] (default `WHEEL_RUN_DEFAULTS[3].wave_speed`, 25 m/s): (c_p / wave_speed)²
    rounded to a whole number, at least 1, so that every soil runs at about the same time
    step (the CFL limit goes with h / c_p) and a stiffer soil costs no more steps. The
    paper's clays: 20 % 8.13 → × 8, 15 % 12.06 → × 12 (c_p 71 and 87 m/s), the settings
    measured against unscaled and lighter-scaled runs (`WHEEL_RUN_DEFAULTS`)."""
    wave_speed = WHEEL_RUN_DEFAULTS[3].wave_speed if wave_speed is None else wave_speed
    if not wave_speed > 0:
        raise ValueError(f"wave_speed must be positive [m/s], got {wave_speed}")
    return float(max(1, round((p_wave_speed(soil) / float(wave_speed)) ** 2)))

#: 3D wheel test: neighbour lists rebuilt every WHEEL_REBUILD_CFL / cfl steps, the same time
#: between rebuilds at any CFL (20 steps at CFL 0.2; `wheel_rebuild_every`)
WHEEL_REBUILD_CFL = 4.0

#: the mass scaling up to which that schedule holds; beyond it the steps are √ longer and
#: the rebuilds √ more often (`wheel_rebuild_every`)
WHEEL_REBUILD_MASS_SCALE = 4.0


def wheel_rebuild_every(cfl: float, mass_scale: float = 1.0) -> int:
    """Steps between neighbour-list rebuilds in a 3D wheel test: WHEEL_REBUILD_CFL / cfl (20
    at CFL 0.2, 13 at 0.3), i.e. every 4·1.3 dx / c_p of time, so that the half skin (0.15
    dx) holds for particles up to 0.15 dx / (rebuild_every · dt) ≈ 0.03 c_p whatever the
    CFL: about 2 m/s in the paper's clays, 0.9 m/s under mass scaling × 4 (twice the rim
    speed at slip 0.5); faster ones raise flag 16 (at CFL 0.3 with 20 steps, a limit of 0.6
    m/s, the 20 % clay's 5000 N / 0.4 did, wheel3d_grid_cfl03.md). Mass scaling beyond
    `WHEEL_REBUILD_MASS_SCALE` slows c_p, and with it the limit, by √(mass_scale / 4) while
    the wheel's speeds stay: the rebuilds come that much more often (9 steps at CFL 0.3 and
    × 8, 8 at × 12), keeping the time between them, and the limit, those of × 4."""
    if not cfl > 0:
        raise ValueError(f"cfl must be positive, got {cfl}")
    slower = math.sqrt(max(1.0, float(mass_scale) / WHEEL_REBUILD_MASS_SCALE))
    return max(1, int(round(WHEEL_REBUILD_CFL / (float(cfl) * slower))))

#: [m] how much longer each rerun of a run that is not steady travels (`wheel_travels`): the
#: 3D steady window's smoothing span and shortest window (`_results.STEADY_SMOOTH_TRAVEL[3]`)
WHEEL_TRAVEL_STEP = 0.5


def wheel_run_settings(dim: int, soil: SPHSoil | None = None, **given) -> dict:
    """The run settings of a `dim`-D wheel test: `given` (spacing, speed, travel, frames,
    snapshots, mass_scale, max_travel, cfl, wave_speed; None: not given) over
    `WHEEL_RUN_DEFAULTS[dim]`. A mass_scale left None is `soil`'s (`wheel_mass_scale` of
    the wave_speed; None where no soil is given). A given travel without a given max_travel
    fixes the travel (max_travel = travel): only a run left at the default travel extends
    itself (`wheel_travels`)."""
    if dim not in WHEEL_RUN_DEFAULTS:
        raise ValueError(f"dim must be 2 (plane strain) or 3, got {dim}")
    unknown = set(given) - {f.name for f in dataclasses.fields(WheelRunDefaults)}
    if unknown:
        raise TypeError(f"not a wheel run setting: {', '.join(sorted(unknown))}")
    out = dataclasses.asdict(WHEEL_RUN_DEFAULTS[dim])
    given = {k: v for k, v in given.items() if v is not None}
    if "travel" in given and "max_travel" not in given:
        given["max_travel"] = given["travel"]
    out.update(given)
    if out["mass_scale"] is None and soil is not None:
        out["mass_scale"] = wheel_mass_scale(soil, out["wave_speed"])
    if not float(out["travel"]) > 0:
        raise ValueError(f"travel must be positive [m], got {out['travel']}")
    if not float(out["cfl"]) > 0:
        raise ValueError(f"cfl must be positive, got {out['cfl']}")
    if not float(out["max_travel"]) >= float(out["travel"]):
        raise ValueError(f"max_travel ({out['max_travel']} m) must be at least the travel "
                         f"({out['travel']} m)")
    return out


def wheel_travels(travel: float, max_travel: float, frames: int) -> tuple:
    """The (travel [m], frames) a wheel run tries in turn until it is steady: `travel`, then
    `WHEEL_TRAVEL_STEP` more each time while it stays within `max_travel` (the last one
    `max_travel` itself where the steps do not land on it), each with `frames` in proportion
    to its travel (the same travel per frame: 1.5, 2.0, 2.5 m in 60, 80, 100 frames). Each is
    a fresh run in a bin long enough for it (`wheel_bin_length`), not a continuation."""
    travel, max_travel = float(travel), float(max_travel)
    out = [travel]
    while out[-1] + WHEEL_TRAVEL_STEP <= max_travel + 1e-9:
        out.append(round(out[-1] + WHEEL_TRAVEL_STEP, 9))
    if out[-1] < max_travel - 1e-9:
        out.append(max_travel)
    return tuple((t, max(1, int(round(frames * t / travel)))) for t in out)


#: soil ahead of the wheel centre's last position [radii] by dimension. 2D: with
#: plane-strain sinkage of 60–170 mm the heap reaches about 1.5 r ahead of the centre; 0.3 m
#: past the rim let it touch the end wall. 3D (sinkage 30–80 mm, the rut's soil pushed to the
#: sides): 1.5 r (0.62 m for the paper's wheel) against 2.5 r on the 16 paper conditions,
#: 0.87 of the particle-steps, all steady, every change within 2.6 standard errors
#: (benchmarks/results/wheel3d_ahead062_grid_vs_grid.md)
WHEEL_BIN_AHEAD_RADII = {2: 2.5, 3: 1.5}


def wheel_bin_length(radius, travel, speed, ramp, ahead=None, dim=2):
    """(x_start, length) [m] of a wheel test's bin: the wheel starts r + 0.1 m from the back
    wall, travels `travel` at `speed` after the ω ramp (`speed`·`ramp` allowed for it) and
    ends `ahead` [m] (default `WHEEL_BIN_AHEAD_RADII[dim]` radii: 2.5 in 2D, 1.5 in 3D)
    short of the front wall. The 3D scene rounds the length to whole rows of dx
    (`wheel_test_3d`)."""
    ahead = WHEEL_BIN_AHEAD_RADII[dim] * radius if ahead is None else float(ahead)
    if not ahead > radius:
        raise ValueError(f"ahead must exceed the wheel radius {radius} m (the rim would reach "
                         f"the end wall), got {ahead}")
    x_start = radius + 0.1
    return x_start, x_start + travel + speed * ramp + ahead


def wheel_bin_breadth(breadth, spacing, width=WHEEL_WIDTH):
    """The breadth [m] a 3D wheel test's bin is simulated with: the half breadth (at least
    the wheel's half `width` and two rows) rounded to whole rows of `spacing`
    (`whole_rows`), doubled. The paper's 570 mm is 9.5 rows of 30 mm a side: 600 mm at
    dx 30 mm, 550 mm at 25, 560 mm at 20 (600 mm is whole rows at all three)."""
    return 2.0 * whole_rows(max(0.5 * float(breadth), 0.5 * float(width) + 2 * float(spacing)),
                            spacing)


def wheel_test(soil: SPHSoil, *, radius=WHEEL_RADIUS, width=WHEEL_WIDTH, load=5000.0, slip=0.2,
               speed=0.5, spacing=0.02, travel=0.8, depth=0.4, settle=WHEEL_SETTLE_S,
               ramp=WHEEL_RAMP_S, dtype=jnp.float64, wall_layers=3, cfl=0.2, ahead=None,
               **config):
    """Single-wheel test: rigid wheel of `radius` [m], `width` [m] under `load` [N] (vertical
    motion free), ω ramped over `ramp` [s] after settling for `settle` [s], forward speed
    v = r ω (1 − s) (eq. 2) with steady v = `speed` [m/s]; travels `travel` [m] at speed.
    Bin: `depth` deep (rounded to whole rows of `spacing`, `whole_rows`; `meta["surface"]` is
    the soil surface the sinkage is measured from), long enough for the start, the travel and
    `ahead` [m] beyond the wheel centre's last position (`wheel_bin_length`; default 2.5
    radii, `WHEEL_BIN_AHEAD_RADII[2]`)."""
    depth = whole_rows(depth, spacing)
    x_start, length = wheel_bin_length(radius, travel, speed, ramp, ahead)
    soil_x = _lattice(0.0, length, 0.0, depth, spacing)
    wall_x = _walls(length, depth + 2 * spacing, spacing, wall_layers)
    pad = (wall_layers + 4) * spacing
    omega_target = speed / (radius * (1.0 - slip))
    cfg_kwargs = dict(body=RigidWheel(radius), art_stress=0.3 if soil.c else 0.0)
    cfg_kwargs.update(config)
    # the time step covers rim speeds up to slip 0.5 (and the actual one above), so that the
    # runs of a slip sweep share one Config and one compilation
    rim_speed = speed / (1.0 - max(slip, 0.5))
    cfg = _config(soil, spacing=spacing, dt=time_step(soil, spacing, cfl=cfl,
                                                     speed=speed + rim_speed),
                 n_soil=len(soil_x), n_wall=len(wall_x),
                 domain=(-pad, length + pad, -pad, depth + 2 * radius + pad), **cfg_kwargs)
    load_w = load / width
    z = jnp.zeros((), dtype)
    body = Body(centre=jnp.array([x_start, depth + radius + 0.5 * spacing], dtype),
                velocity=jnp.zeros(2, dtype), omega=z, load=z + load_w,
                mass=z + load_w / 9.81, damping=z + 40.0, slip=z + slip,
                omega_target=z + omega_target, rate=z, t_start=z + settle, t_ramp=z + ramp,
                force=jnp.zeros(2, dtype), moment=z, impulse=jnp.zeros(2, dtype),
                angular_impulse=z)
    state = _state(soil_x, wall_x, soil, cfg, body, dtype, depth)
    duration = settle + ramp + travel / speed
    return Scene(cfg, state, _cast_soil(soil, dtype),
                 {"kind": "wheel", "radius": radius, "width": width, "load": load, "slip": slip,
                  "speed": speed, "surface": depth, "settle": settle, "ramp": ramp,
                  "duration": duration})


def mass_scaled(soil: SPHSoil, mass_scale: float, gravity: float = 9.81):
    """Mass scaling for a quasi-static test: the soil's inertia × `mass_scale` with its weight
    ρ g kept. Returns (the soil with density × mass_scale, the gravity ÷ mass_scale [m/s²]):
    the momentum balance ρ_m dv/dt = ∇·σ + ρ g reads the same at rest (the geostatic stress
    is unchanged), waves are √mass_scale slower and so is the CFL time step's limit: a run
    takes √mass_scale fewer steps for the same travel. The particle volumes m/ρ, the
    elasticity, the strength and the contact law are unchanged; a body's mass must scale
    with it (its weight kept). Explicit FE codes do the same for quasi-static runs (Abaqus:
    "mass scaling"); what it changes in a wheel run is measured, not assumed
    (benchmarks/results/wheel3d_mass_scale.md)."""
    if not mass_scale >= 1.0:
        raise ValueError(f"mass_scale must be ≥ 1, got {mass_scale}")
    if mass_scale == 1.0:
        return soil, gravity
    return soil.replace(density=soil.density * mass_scale), gravity / mass_scale


def wheel_test_3d(soil: SPHSoil, *, radius=WHEEL_RADIUS, width=WHEEL_WIDTH, load=5000.0, slip=0.2,
                  speed=0.5, spacing=0.02, travel=0.8, depth=WHEEL_BIN_DEPTH[3],
                  breadth=WHEEL_BIN_BREADTH, symmetry=False, side_walls=SideWalls.DUMMY,
                  settle=WHEEL_SETTLE_S, ramp=WHEEL_RAMP_S, mass_scale=1.0,
                  dtype=jnp.float64, wall_layers=3, cfl=0.2, ahead=None, **config):
    """Single-wheel test in 3D: a rigid cylinder of `radius` and `width` [m] with flat sides
    (sharp tread edge) under `load` [N], axis along y through y = 0 (the wheel's mid-plane),
    driven as `wheel_test` (ω ramped after settling, v = rω(1 − s), eq. 2). Bin: `breadth`
    [m] across, centred on the mid-plane (default the paper's 570 mm; its half rounded to
    whole rows, at least the wheel's half width and two rows: `wheel_bin_breadth`, 600 mm at
    dx 30 mm), `depth` deep (default the paper's 300 mm), length as in 2D with `ahead` [m]
    beyond the wheel's last position (default 1.5 radii, `WHEEL_BIN_AHEAD_RADII[3]`;
    `wheel_bin_length`), rounded to whole rows of dx. With `symmetry` only the half
    y ≥ 0 is simulated against a free-slip symmetry plane at the mid-plane: half the
    particles, the same forces (`Body.force` and `moment` are the whole wheel's, N and N·m,
    either way). Side walls as `side_walls` (`SideWalls`: rough dummy particles or free
    slip). No artificial stress (not built in 3D yet). `mass_scale` (≥ 1): the soil's and the
    wheel's inertia × mass_scale, their weights kept (`mass_scaled`)."""
    soil, gravity = mass_scaled(soil, mass_scale)
    depth = whole_rows(depth, spacing)
    half = 0.5 * wheel_bin_breadth(breadth, spacing, width)
    x_start, length = wheel_bin_length(radius, travel, speed, ramp, ahead, dim=3)
    length = whole_rows(length, spacing)
    omega_target = speed / (radius * (1.0 - slip))
    rim_speed = speed / (1.0 - max(slip, 0.5))
    z = jnp.zeros((), dtype)
    body = Body(centre=jnp.array([x_start, 0.0, depth + radius + 0.5 * spacing], dtype),
                velocity=jnp.zeros(3, dtype), omega=z, load=z + load, mass=z + load / gravity,
                damping=z + 40.0, slip=z + slip, omega_target=z + omega_target, rate=z,
                t_start=z + settle, t_ramp=z + ramp, force=jnp.zeros(3, dtype), moment=z,
                impulse=jnp.zeros(3, dtype), angular_impulse=z)
    cfg_kwargs = dict(body=RigidWheel(radius, 0.5 * width),
                      rebuild_every=wheel_rebuild_every(cfl, mass_scale),
                      gravity=gravity)
    cfg_kwargs.update(config)
    cfg, state = _bin_3d(soil, length, half, depth, spacing, wall_layers, symmetry,
                         2 * radius, body,
                         time_step(soil, spacing, cfl=cfl, speed=speed + rim_speed), dtype,
                         cfg_kwargs, side_walls)
    duration = settle + ramp + travel / speed
    return Scene(cfg, state, _cast_soil(soil, dtype),
                 {"kind": "wheel", "dim": 3, "radius": radius, "width": width, "load": load,
                  "slip": slip, "speed": speed, "surface": depth, "breadth": 2 * half,
                  "symmetry": bool(symmetry), "side_walls": SideWalls(side_walls).value,
                  "settle": settle, "ramp": ramp, "mass_scale": float(mass_scale),
                  "duration": duration})
