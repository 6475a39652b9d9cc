"""Results of the virtual tests: wheel time series, steady state, rim stresses and contact
angles; plate pressure–sinkage curve; column runout. NumPy post-processing, SI units."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._angles import DegreeAngles
from ._rim import RimProfile, contact_angles_from_rim
from ._solver import _contact, _stress_forces, _stress_forces_3d

__all__ = ["WheelResult", "contact_forces", "frame_angles", "frame_mean_angles",
           "mean_profile", "mean_standard_error",
           "rim_contact_profile", "rim_profile_from_forces", "rut_and_bow_wave",
           "rut_cross_section", "savgol", "wheel_plane_contact",
           "soil_surface", "steady_means", "steady_window", "wheel_result"]


def savgol(y, window: int = 7, order: int = 2, *, edge: str = "interp"):
    """Savitzky–Golay smoothing: the least-squares polynomial of `order` over a centred window
    of `window` samples (odd), evaluated at its centre; NumPy only.

    `edge` sets the first and last `window // 2` samples, where no centred window fits:
    "interp" (default; scipy.signal.savgol_filter's mode of that name) evaluates there the one
    polynomial fitted over the first (last) full window; "shrink" fits a shorter, one-sided
    window at each of them. The steady detector (`steady_window`) tests the *change* between
    the last frames, and on white noise the last change under "shrink" scatters 2.8× as much as
    an interior one (15-sample quadratic) against 1.25× under "interp" (see
    `test_savgol_edges_are_not_noisier_than_the_interior`). Series shorter than a window get
    one polynomial of degree ≤ order over all samples.
    """
    if edge not in ("interp", "shrink"):
        raise ValueError(f"edge must be 'interp' or 'shrink', got {edge!r}")
    y = np.asarray(y, dtype=float)
    n = y.size
    half = max(1, window // 2)
    width = 2 * half + 1
    if n == 0:
        return y.copy()
    if n <= width:
        t = np.arange(n, dtype=float)
        deg = min(order, n - 1)
        return np.polyval(np.polyfit(t, y, deg), t) if deg > 0 else np.full(n, y.mean())
    out = np.empty_like(y)
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        if edge == "interp" and hi - lo < width:
            continue
        t = np.arange(lo, hi) - i
        deg = min(order, hi - lo - 1)
        out[i] = np.polyval(np.polyfit(t, y[lo:hi], deg), 0.0) if deg > 0 else y[lo:hi].mean()
    if edge == "interp":
        t = np.arange(width, dtype=float)
        out[:half] = np.polyval(np.polyfit(t, y[:width], order), t[:half])
        out[n - half:] = np.polyval(np.polyfit(t, y[n - width:], order), t[width - half:])
    return out


#: the steady window's smoothing span and shortest window [m of travel], by dimension
#: (`steady_window`'s `smooth_travel` and `min_travel` for a run's `steady_means`). In 3D the
#: steady sinkage swings by about ±1.5 mm with a period of about 0.5 m (20 % clay, 7000 N /
#: 0.2 over 2 m: benchmarks/results/wheel3d_travel.md); smoothed over 0.165 m the rule
#: follows the swing and its window starts at the last steep flank (0.08–0.54 m windows,
#: pull-trend standard errors up to 9 % of W per metre), smoothed over a period it finds the
#: end of the transient (0.77–1.52 m windows from 1.25 m of travel on). A 3D window must also
#: span a period, so that its trends are not a swing's.
STEADY_SMOOTH_TRAVEL = {2: 0.165, 3: 0.5}
STEADY_MIN_TRAVEL = {2: 0.09, 3: 0.5}


def steady_window(sinkage, travel, t, t_from, *, slope: float = 0.02,
                  smooth_travel: float = STEADY_SMOOTH_TRAVEL[2],
                  min_travel: float = STEADY_MIN_TRAVEL[2]):
    """Index of the first frame of the steady window and whether one was found.

    The paper (section 5, Fig. 13) calls the drive steady "when the absolute change in sinkage
    between adjacent time steps is less than 0.5 mm", on Savitzky–Golay smoothed curves, without
    stating how far apart its frames are. A per-frame tolerance makes the verdict depend on how
    often frames are written (halve the spacing and every change halves), so we state the rule
    per distance travelled: after `t_from` [s] (settling and ω ramp), the smoothed sinkage
    changes by less than `slope` × (travel between the frames), from that frame to the end.
    The default 0.02 is 0.5 mm per 25 mm of travel, close to the paper's 0.5 mm at our default
    frame spacing (40 frames over settling, ramp and 0.8 m at 0.5 m/s: 23.6 mm per frame,
    0.47 mm). Smoothing: quadratic Savitzky–Golay (`savgol`, its default "interp" ends, so
    the last frames, which decide the verdict, are not noisier than the others) over a window
    of `smooth_travel` [m] of travel (an odd number of frames, at least 5: 7 at 40 frames, 15
    at the calibration's 80); the window must span at
    least `min_travel` [m] (and 4 frames). When none does, returns (start of the last
    `min_travel`, False).

    sinkage [m] and travel [m] (wheel centre x) per frame, t [s] the frame times.
    """
    z = np.asarray(sinkage, dtype=float)
    x = np.asarray(travel, dtype=float)
    t = np.asarray(t, dtype=float)
    n = len(z)
    moving = t >= t_from
    dx = np.abs(np.diff(x, prepend=x[0]))
    step = float(np.median(dx[moving][1:])) if moving.sum() > 1 else 0.0
    if not step > 0:
        return max(0, n - 4), False
    window = max(5, int(round(smooth_travel / step)) | 1)
    min_frames = max(4, int(math.ceil(min_travel / step - 1e-9)))
    s = savgol(z, window=window)
    change = np.abs(np.diff(s, prepend=s[0]))
    ok = moving & (change < slope * np.maximum(dx, 1e-12))
    # longest run of ok frames reaching the end of the series
    i = n
    while i > 0 and ok[i - 1]:
        i -= 1
    if n - i >= min_frames:
        return i, True
    return max(0, n - min_frames), False


def contact_forces(state, cfg, soil) -> np.ndarray:
    """Penalty contact force on each soil particle of a wheel state, from the solver's own
    contact law (one place): (N, 2) [N/m] (force per unit width) in 2D, (N, 3) [N] in 3D."""
    import jax.numpy as jnp

    x = state.x[: cfg.n_soil]
    mass = soil.density * cfg.spacing**cfg.dim
    forces = _stress_forces if cfg.dim == 2 else _stress_forces_3d
    acc = forces(state, soil, cfg)[0][: cfg.n_soil] if cfg.stick_predictor else None
    f, _, _ = _contact(x, state.v[: cfg.n_soil], mass, state.body, soil, cfg,
                       jnp.ones(cfg.n_soil, bool), acc)
    return np.asarray(f, dtype=float)


def rim_profile_from_forces(positions, forces, wheel_centre, wheel_radius, spacing, *,
                            bins: int = 90) -> RimProfile:
    """Normal and shear contact stress on the rim [Pa] binned by rim angle, from per-particle
    contact forces `forces` (N, 2) [N/m] on the soil at `positions` (N, 2) [m] (force per unit
    width over the bin's arc length r·Δθ); per-particle values are force / dx. θ from the
    downward vertical, positive ahead; τ is the shear on the rim along increasing θ (at the
    bottom: forward), i.e. positive when it drives the wheel, as τ of eq. 3."""
    x = np.asarray(positions, dtype=float)
    f = np.asarray(forces, dtype=float)
    rel = x - np.asarray(wheel_centre, dtype=float)
    normal = rel / np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-12)[:, None]
    theta = np.degrees(np.arctan2(rel[:, 0], -rel[:, 1]))
    tangent = np.stack([-normal[:, 1], normal[:, 0]], axis=1)   # direction of increasing θ
    fn = np.sum(f * normal, axis=1)
    tau_p = -np.sum(f * tangent, axis=1)   # reaction on the rim along +θ
    touching = np.hypot(f[:, 0], f[:, 1]) > 0
    edges = np.linspace(-90.0, 90.0, bins + 1)
    sel = touching & (theta > -90) & (theta < 90)
    idx = np.clip(np.searchsorted(edges, theta[sel]) - 1, 0, bins - 1)
    arc = wheel_radius * math.radians(edges[1] - edges[0])
    sum_n = np.bincount(idx, weights=fn[sel], minlength=bins)
    sum_t = np.bincount(idx, weights=tau_p[sel], minlength=bins)
    count = np.bincount(idx, minlength=bins)
    return RimProfile(0.5 * (edges[1:] + edges[:-1]), sum_n / arc, sum_t / arc, count,
                      theta[sel], fn[sel] / spacing)


def wheel_plane_contact(positions, forces, wheel_centre, modelled_width):
    """A 3D wheel's contact seen in its plane (x, z): positions (N, 2) [m] and contact forces
    per unit width (N, 2) [N/m] (the forces summed across the tread, divided by the width of
    tread the scene models, `modelled_width` [m]: half the wheel against a symmetry plane)
    and the centre (x, z), so the plane-strain rim profile (`rim_profile_from_forces`) gives
    the contact stresses averaged across the tread."""
    p, f = np.asarray(positions, dtype=float), np.asarray(forces, dtype=float)
    c = np.asarray(wheel_centre, dtype=float)
    return p[:, [0, 2]], f[:, [0, 2]] / modelled_width, c[[0, 2]]


def modelled_width(cfg) -> float:
    """The width [m] of tread a 3D wheel scene models: the wheel's, or half of it against the
    symmetry plane."""
    return cfg.body.half_width * (1.0 if cfg.symmetry else 2.0)


def rim_contact_profile(state, cfg, soil, *, bins: int = 90) -> RimProfile:
    """`rim_profile_from_forces` of a wheel state's contact forces (`contact_forces`; in 3D
    averaged across the tread, `wheel_plane_contact`)."""
    x = np.asarray(state.x[: cfg.n_soil], dtype=float)
    f = contact_forces(state, cfg, soil)
    centre = np.asarray(state.body.centre, dtype=float)
    if cfg.dim == 3:
        x, f, centre = wheel_plane_contact(x, f, centre, modelled_width(cfg))
    return rim_profile_from_forces(x, f, centre, cfg.body.radius, cfg.spacing, bins=bins)


def mean_profile(profiles) -> RimProfile:
    """Frame-averaged rim profile (bin means; all frames' rim particles pooled)."""
    return RimProfile(
        profiles[0].theta_deg, np.mean([p.sigma_n for p in profiles], axis=0),
        np.mean([p.tau for p in profiles], axis=0), np.sum([p.count for p in profiles], 0),
        np.concatenate([p.particle_theta_deg for p in profiles]),
        np.concatenate([p.particle_sigma_n for p in profiles]))


@dataclasses.dataclass(frozen=True)
class WheelResult(DegreeAngles):
    """Steady-state single-wheel result (SI: angles θf, θm, θr in radians, `theta_f_deg`
    etc. in degrees; forces for the wheel width)."""

    sinkage_m: float
    drawbar_pull_N: float
    torque_Nm: float
    vertical_force_N: float
    theta_f: float
    theta_m: float
    theta_r: float
    steady: bool
    steady_from_s: float
    series: dict
    profile: RimProfile | None = None

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in (
            "sinkage_m", "drawbar_pull_N", "torque_Nm", "vertical_force_N", "theta_f_deg",
            "theta_m_deg", "theta_r_deg", "steady")}


def wheel_series(series, meta):
    """Per-frame wheel quantities for the wheel width: t [s], x [m] and sinkage [m] (below the
    undisturbed surface) at the frame's end, drawbar_pull [N], vertical_force [N] and torque
    [N·m] averaged over the frame's steps (`mean_force`, `mean_moment`; the end-of-frame
    values where a series has no means), omega [rad/s] (2D: the forces per unit width times
    the width; 3D: the whole wheel's). The contact force of one step scatters: on the 3D rig
    at dx 30 mm the drawbar pull sampled at the frames' last steps scattered by 50–160 N
    (benchmarks/results/wheel3d_dx30_t12.md)."""
    r, surface = meta["radius"], meta["surface"]
    dim = meta.get("dim", 2)
    b = meta["width"] if dim == 2 else 1.0
    centre = np.asarray(series["centre"], dtype=float)
    force = np.asarray(series.get("mean_force", series["force"]), dtype=float)
    moment = np.asarray(series.get("mean_moment", series["moment"]), dtype=float)
    return {
        "t": np.asarray(series["t"], dtype=float),
        "x": centre[:, 0],
        "sinkage": surface - (centre[:, dim - 1] - r),
        "drawbar_pull": b * force[:, 0],
        "vertical_force": b * force[:, dim - 1],
        "torque": b * moment,
        "omega": np.asarray(series["omega"], dtype=float),
    }


def frame_angles(profiles, *, threshold: float = 0.02) -> np.ndarray:
    """(frames, 3) array of (θf, θm, θr) [deg]: `contact_angles_from_rim` of each frame's rim
    profile (NaN where a frame has none)."""
    return np.array([contact_angles_from_rim(p, threshold=threshold) for p in profiles],
                    float).reshape(-1, 3)


def frame_mean_angles(profiles, *, threshold: float = 0.02):
    """(θf, θm, θr) [deg]: `frame_angles` averaged over the frames (as the paper averages its
    per-frame angles over the steady window; the extreme particle of a pooled profile would
    be the extreme over all frames instead)."""
    per = frame_angles(profiles, threshold=threshold)
    ok = np.isfinite(per)
    return tuple(float(per[ok[:, k], k].mean()) if ok[:, k].any() else math.nan
                 for k in range(3))


#: the largest lag-1 autocorrelation `mean_standard_error` takes from a series (a window of
#: a slowly drifting series reads ρ near 1: the factor √((1+ρ)/(1−ρ)) then stops at √19)
MAX_LAG1_CORRELATION = 0.9


def mean_standard_error(y) -> float:
    """Standard error of the mean of the serially correlated samples `y` (units of y; NaN
    values dropped; NaN with fewer than 3 left): s/√n · √((1 + ρ)/(1 − ρ)), s the sample
    standard deviation and ρ the lag-1 autocorrelation (the variance of the mean of an AR(1)
    process for n ≫ 1/(1 − ρ): the effective sample size n (1 − ρ)/(1 + ρ)). ρ is the sample
    estimate r plus Kendall's bias correction (1 + 4r)/n (r reads low on a short series with
    its mean removed: without it the error of a 40-sample series of ρ = 0.8 reads 21 % low),
    clipped to [0, MAX_LAG1_CORRELATION]. What the scatter of a steady window's frames lets
    its mean resolve, the uncertainty of one virtual measurement."""
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    n = len(y)
    if n < 3:
        return math.nan
    d = y - y.mean()
    var = float(d @ d)
    if var == 0.0:
        return 0.0
    r = float(d[1:] @ d[:-1]) / var
    rho = min(max(r + (1.0 + 4.0 * r) / n, 0.0), MAX_LAG1_CORRELATION)
    return math.sqrt(var / (n - 1) / n * (1.0 + rho) / (1.0 - rho))


STEADY_KEYS = ("sinkage", "drawbar_pull", "torque", "vertical_force")

#: the steady state's limits besides the sinkage rule (`steady_window`): over the averaging
#: window, the frame-mean drawbar pull's trend at most 2 % of the load W per metre of travel
#: (the 3D issue's figure), and over the kept snapshots the heap ahead gathering at most 5 %
#: of the section the wheel sweeps (sinkage × width) per metre (the plane-strain wheel
#: bulldozing the 20 % clay at 7000 N gathers 25–45 %: benchmarks/results/steady.md)
PULL_TREND_LIMIT = 0.02
HEAP_GROWTH_LIMIT = 0.05


def _slope_and_se(x, y):
    """Least-squares slope of y against x and its standard error from the residuals (NaN
    with fewer than 3 points)."""
    slope = float(np.polyfit(x, y, 1)[0])
    if len(x) < 3:
        return slope, math.nan
    dx = x - x.mean()
    resid = y - y.mean() - slope * dx
    return slope, math.sqrt(float(resid @ resid) / (len(x) - 2) / float(dx @ dx))


def steady_state(sinkage_steady: bool, travel, pull, heap_x, heap_volume, load: float,
                 swept_area: float) -> dict:
    """The steady verdict of a wheel run and its parts. `sinkage_steady`: the paper's rule
    (`steady_window`); `travel` [m] and `pull` [N] the series over the averaging window
    (`WheelRun.steadiness`: the frames the steady means average); `heap_x` [m] the wheel centre
    and `heap_volume` [m³] the heap ahead (soil above the undisturbed level within 3 radii
    ahead, for the whole wheel) per snapshot; `load` W [N]; `swept_area` [m²] sinkage × wheel
    width. Returns `pull_trend_W_per_m` (least-squares slope of the pull against the travel, per
    W [1/m]) and `pull_trend_se_W_per_m` (its standard error from the fit's residuals: what the
    frames' scatter lets the trend resolve; NaN with fewer than 3 frames), `heap_growth_ratio`
    (the heap's volume slope [m³/m] over `swept_area`: the share of the swept soil gathered
    ahead per metre) and `heap_growth_se` (its standard error, likewise), and `steady`: the
    sinkage rule and |pull trend| ≤ `PULL_TREND_LIMIT` and heap growth ≤ `HEAP_GROWTH_LIMIT`.
    With fewer than 3 snapshots the trends are NaN and the verdict is the sinkage rule's."""
    travel, pull = np.asarray(travel, float), np.asarray(pull, float)
    heap_x, heap_volume = np.asarray(heap_x, float), np.asarray(heap_volume, float)
    if len(heap_x) < 3 or np.ptp(heap_x) <= 0 or np.ptp(travel) <= 0:
        return {"pull_trend_W_per_m": math.nan, "pull_trend_se_W_per_m": math.nan,
                "heap_growth_ratio": math.nan, "heap_growth_se": math.nan,
                "steady": bool(sinkage_steady)}
    trend, se = _slope_and_se(travel, pull)
    trend, se = trend / load, se / load
    growth, growth_se = _slope_and_se(heap_x, heap_volume)
    growth, growth_se = growth / max(swept_area, 1e-12), growth_se / max(swept_area, 1e-12)
    return {"pull_trend_W_per_m": trend, "pull_trend_se_W_per_m": se,
            "heap_growth_ratio": growth, "heap_growth_se": growth_se,
            "steady": bool(sinkage_steady and abs(trend) <= PULL_TREND_LIMIT
                           and growth <= HEAP_GROWTH_LIMIT)}


def steady_means(ws, t_drive: float, dim: int = 2):
    """Steady-state means of a wheel series `ws` (`wheel_series`): (dict of the mean sinkage
    [m], drawbar_pull [N], torque [N·m], vertical_force [N] over the steady window,
    steady, steady_from_s); `t_drive` [s]: settling plus ω ramp, before which nothing counts;
    the window's smoothing and shortest span those of `dim` (`STEADY_SMOOTH_TRAVEL`,
    `STEADY_MIN_TRAVEL`)."""
    i0, steady = steady_window(ws["sinkage"], ws["x"], ws["t"], t_drive,
                               smooth_travel=STEADY_SMOOTH_TRAVEL[dim],
                               min_travel=STEADY_MIN_TRAVEL[dim])
    mean = {k: float(np.mean(np.asarray(ws[k])[i0:])) for k in STEADY_KEYS}
    return mean, bool(steady), float(np.asarray(ws["t"])[i0])


def wheel_result(scene, series, states=(), *, threshold: float = 0.02) -> WheelResult:
    """Steady-state means (`steady_means`, over the steady window after the ω ramp) of
    sinkage, drawbar pull, torque, vertical force; contact angles from the rim contact
    stresses of each of the `states` given (the last frames), averaged (`frame_mean_angles`),
    θf/θr at `threshold` of the peak normal stress."""
    meta = scene.meta
    ws = wheel_series(series, meta)
    mean, steady, steady_from = steady_means(ws, meta["settle"] + meta["ramp"],
                                             meta.get("dim", 2))
    profile = None
    angles = (math.nan, math.nan, math.nan)
    if states:
        profiles = [rim_contact_profile(s, scene.cfg, scene.soil) for s in states]
        profile = mean_profile(profiles)
        angles = frame_mean_angles(profiles, threshold=threshold)
    return WheelResult(mean["sinkage"], mean["drawbar_pull"], mean["torque"],
                       mean["vertical_force"], *(math.radians(a) for a in angles), steady=steady,
                       steady_from_s=steady_from, series=ws, profile=profile)


def soil_surface(positions, spacing, x) -> np.ndarray:
    """Height [m] of the soil's free surface at each abscissa `x` [m]: the top of the highest
    particle (centre + dx/2) whose centre lies within one spacing dx of x; NaN where none."""
    p = np.asarray(positions, dtype=float)
    out = []
    for xi in np.atleast_1d(np.asarray(x, dtype=float)):
        near = np.abs(p[:, 0] - xi) < spacing
        out.append(p[near, 1].max() + 0.5 * spacing if near.any() else math.nan)
    return np.asarray(out)


def rut_and_bow_wave(positions, wheel_centre, wheel_radius, surface, spacing, *,
                     x_from: float | None = None) -> dict:
    """What the wheel left behind and pushes ahead, from one particle state [m].

    `rut_depth_m`: mean depth of the free surface below the undisturbed level `surface`
    between 1 and 3 wheel radii behind the centre, and not behind `x_from` [m] when given
    (the wheel's centre where the drive began: behind it lies the soil the wheel pushed back
    while it sank in and spun up, not a rut) (positive: a rut; the Bekker–Wong wheel leaves
    one as deep as its sinkage: its pressure–sinkage law, eq. 1, compacts the soil);
    `bow_wave_m`: the highest surface above `surface` within 2 radii ahead of the centre (the
    bulldozed heap); `bow_wave_area_m2`: the area of soil above `surface` within 3 radii
    ahead of the centre [m², per unit width: the particles above `surface` times dx²]. In
    plane strain, soil that leaves a rut at constant volume can only go there, so the heap
    grows by about the rut depth per metre of travel. `rut_depth_m` is NaN when `x_from`
    leaves no soil to read behind the wheel."""
    xc = float(np.asarray(wheel_centre, dtype=float)[0])
    p = np.asarray(positions, dtype=float)
    lo = max(xc - 3.0 * wheel_radius, float(p[:, 0].min()) + spacing,
             -math.inf if x_from is None else float(x_from))
    behind = np.linspace(lo, xc - wheel_radius, 11)
    ahead = np.linspace(xc, xc + 2.0 * wheel_radius, 21)
    # the heap's area: the soil above the undisturbed level, each particle dx² (its share of
    # the soil at the initial packing: the heap measured as the soil moved into it)
    heap = (p[:, 0] >= xc) & (p[:, 0] <= xc + 3.0 * wheel_radius) & (p[:, 1] > surface)
    rut = (float(np.nanmean(surface - soil_surface(p, spacing, behind)))
           if lo < xc - wheel_radius else math.nan)
    return {"rut_depth_m": rut,
            "bow_wave_m": float(np.nanmax(soil_surface(p, spacing, ahead)) - surface),
            "bow_wave_area_m2": float(heap.sum()) * spacing ** 2}


def rut_cross_section(positions, wheel_centre, wheel_radius, surface, spacing, *,
                      x_from: float | None = None) -> dict:
    """Cross-section of the rut a 3D wheel leaves behind it, from one particle state [m].

    The free surface (top of the highest particle, centre + dx/2) in bands of one spacing dx
    across, from the mid-plane y = 0 outwards (`y_m`: band centres, the particles' |y|), each
    band's height the mean over stations every dx along x between 3 and 1 wheel radii behind
    the centre, not behind `x_from` [m] (the centre where the drive began; as
    `rut_and_bow_wave`): `height_m` (y bands) against the undisturbed level `surface`.
    `rut_depth_m`: surface − height of the band at the mid-plane (the rut depth on the
    mid-plane; positive: a rut); `berm_height_m`: the highest band above `surface` (the side
    berm; ≤ 0 where the soil beside the rut did not rise). NaN where no soil lies behind the
    wheel in that range."""
    p = np.asarray(positions, dtype=float)
    xc = float(np.asarray(wheel_centre, dtype=float)[0])
    lo = max(xc - 3.0 * wheel_radius, float(p[:, 0].min()) + spacing,
             -math.inf if x_from is None else float(x_from))
    hi = xc - wheel_radius
    y = np.abs(p[:, 1])
    n_y = max(1, int(math.ceil(y.max() / spacing)))
    y_m = (np.arange(n_y) + 0.5) * spacing
    if not lo < hi:
        nan = np.full(n_y, math.nan)
        return {"y_m": y_m, "height_m": nan, "rut_depth_m": math.nan,
                "berm_height_m": math.nan}
    stations = np.arange(lo, hi + 1e-9, spacing)
    top = np.full((len(stations), n_y), -math.inf)
    sel = (p[:, 0] >= lo - 0.5 * spacing) & (p[:, 0] <= hi + 0.5 * spacing)
    i_x = np.clip(np.rint((p[sel, 0] - lo) / spacing).astype(int), 0, len(stations) - 1)
    i_y = np.clip((y[sel] / spacing).astype(int), 0, n_y - 1)
    np.maximum.at(top, (i_x, i_y), p[sel, 2] + 0.5 * spacing)
    seen = np.isfinite(top)
    count = seen.sum(axis=0)
    height = np.where(count > 0, np.where(seen, top, 0.0).sum(axis=0) / np.maximum(count, 1),
                      math.nan)
    return {"y_m": y_m, "height_m": height, "rut_depth_m": float(surface - height[0]),
            "berm_height_m": float(np.nanmax(height) - surface)}


def plate_curve(scene, series, *, min_sinkage: float | None = None) -> dict:
    """Pressure–sinkage curve of a plate test and its Bekker fit p = k zⁿ (log–log least
    squares, R² in log space). Sinkage [m] below the undisturbed surface, pressure [Pa] =
    vertical force per unit width / plate width. Points below `min_sinkage` (default one
    particle spacing: the plate is still seating) are left out of the fit."""
    meta = scene.meta
    centre = np.asarray(series["centre"], dtype=float)
    force = np.asarray(series["force"], dtype=float)
    sinkage = meta["surface"] - (centre[:, 1] - meta["half_height"])
    pressure = force[:, 1] / meta["plate_width"]
    zmin = scene.cfg.spacing if min_sinkage is None else min_sinkage
    sel = (sinkage > zmin) & (pressure > 0)
    k = n = r2 = math.nan
    if sel.sum() >= 3:
        lz, lp = np.log(sinkage[sel]), np.log(pressure[sel])
        n, log_k = np.polyfit(lz, lp, 1)
        pred = log_k + n * lz
        r2 = 1.0 - np.sum((lp - pred) ** 2) / np.sum((lp - lp.mean()) ** 2)
        k = math.exp(log_k)
    return {"plate_width_m": meta["plate_width"], "k_Pa_per_m_n": float(k), "n": float(n),
            "r2": float(r2), "max_sinkage_m": float(sinkage.max()), "sinkage": sinkage,
            "pressure": pressure}


def column_result(scene, state, fit=(0.2, 0.8)) -> dict:
    """Deposit of a column collapse: runout, tip, slope and final height [m, deg].

    `runout_m` is the toe of the deposit: the free surface (`soil_surface`, sampled every dx)
    fitted by a line where its height lies within `fit` × H (the front slope, between the
    rounded top edge and the tip) and extrapolated to the floor. `tip_m` is the farthest
    particle with a neighbour within 1.5 dx, plus dx/2: a sheet about 1.5 dx thick runs ahead
    of the deposit and grows with refinement (0.36 / 0.40 / 0.43 m at dx 10 / 5 / 2.5 mm),
    while the surface of the deposit's body converges (tests/test_sph.py), so the toe is the
    measure that a continuum resolves. `slope_deg` is the fitted slope's angle,
    `final_height_m` the height at the wall, `relative_runout` (L∞ − L0)/L0 to compare with
    λ·a for the aspect ratio a = H/L0 (Lube et al. 2005; Lajeunesse et al. 2005: λ 1.2–1.8
    for a < 1.8); `profile_x_m` / `profile_h_m` the sampled surface."""
    dx = scene.cfg.spacing
    x = np.asarray(state.x[: scene.cfg.n_soil], dtype=float)
    l0, h0 = scene.meta["length"], scene.meta["height"]
    order = np.argsort(x[:, 0])[::-1]
    tip = math.nan
    for i in order:
        d2 = np.sum((x - x[i]) ** 2, axis=1)
        d2[i] = np.inf
        if d2.min() < (1.5 * dx) ** 2:
            tip = x[i, 0] + 0.5 * dx
            break
    xs = np.arange(0.5 * dx, x[:, 0].max() + dx, dx)
    hs = soil_surface(x, dx, xs)
    sel = np.isfinite(hs) & (hs >= fit[0] * h0) & (hs <= fit[1] * h0)
    toe = slope = math.nan
    if sel.sum() >= 3:
        b, a = np.polyfit(xs[sel], hs[sel], 1)
        if b < 0:
            toe, slope = -a / b, math.degrees(math.atan(-b))
    near_wall = x[:, 0] < 2 * dx
    height = float(x[near_wall, 1].max() + 0.5 * dx) if near_wall.any() else math.nan
    return {"runout_m": float(toe), "tip_m": float(tip), "slope_deg": float(slope),
            "final_height_m": height, "L0_m": l0, "H_m": h0, "aspect": h0 / l0,
            "relative_runout": float((toe - l0) / l0), "profile_x_m": xs, "profile_h_m": hs}
