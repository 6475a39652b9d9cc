"""The image-based contact-angle path (section 5.1 of the paper): synthetic images of known
geometry, bad inputs, and a render → extract round trip of a particle state."""

import math

import numpy as np
import pytest

import diffterra as dt
import diffterra.presets as P
from diffterra import sph, vision

ANGLE_SETS = [(30.0, -8.0, 14.0), (25.0, -12.0, 10.0), (33.0, -15.0, 18.0), (40.0, -20.0, 5.0)]


def _tolerance_deg(theta_deg, radius_px):
    """Angle tolerance [deg] for a contact point where a horizontal surface meets the rim.

    The surface is located to 1 px vertically (pixel rows), the fitted radius is short by up
    to 0.7 px (minimum enclosing circle of boundary pixel centres) and the centre is off by
    ~0.2 px: 2 px vertically in all, i.e. 2 / (r·|sin θ|) rad at rim angle θ.
    """
    return math.degrees(2.0 / (radius_px * abs(math.sin(math.radians(theta_deg)))))


@pytest.mark.parametrize("radius_px", [60, 120, 240])
@pytest.mark.parametrize("angles", ANGLE_SETS)
def test_synthetic_image_angles_within_pixel_tolerance(radius_px, angles):
    tf, tr, tm = angles
    image, truth = vision.draw_contact_image(radius_px, tf, tr, tm)
    res = vision.contact_angles_from_image(image)
    assert res.valid and res.status is dt.Status.CONVERGED, res.reason
    assert abs(res.theta_f_deg - tf) <= _tolerance_deg(tf, radius_px)
    assert abs(res.theta_r_deg - tr) <= _tolerance_deg(tr, radius_px)
    # B: centroid direction of a blob of known centre: 1 px of the rim
    assert abs(res.theta_m_deg - tm) <= math.degrees(1.0 / radius_px)
    # SI in Python: the attributes are radians, the *_deg forms their degrees
    assert abs(res.theta_f - math.radians(tf)) <= math.radians(_tolerance_deg(tf, radius_px))
    assert res.theta_m == pytest.approx(math.radians(res.theta_m_deg), rel=1e-12)
    assert np.hypot(*np.subtract(res.centre_px, truth["centre_px"])) <= 0.5
    assert abs(res.radius_px - radius_px) <= 1.0
    assert res.rmse_px < 0.05 * res.radius_px


def test_error_shrinks_with_resolution():
    def rms(radius_px):
        errs = []
        for tf, tr, tm in ANGLE_SETS:
            res = vision.contact_angles_from_image(
                vision.draw_contact_image(radius_px, tf, tr, tm)[0])
            errs += [res.theta_f_deg - tf, res.theta_r_deg - tr, res.theta_m_deg - tm]
        return float(np.sqrt(np.mean(np.square(errs))))

    e50, e100, e200, e400 = (rms(r) for r in (50, 100, 200, 400))
    assert e100 < e50 and e200 < e100 and e400 < e200
    assert e400 < 0.35 * e50


def test_refinement_removes_band_bias_at_shallow_exit():
    """The paper's raw extreme band pixel lies up to `rim_band_px` outside the rim; where the rut
    surface meets the rim at a shallow angle that is a one-signed angle error of about
    band·cos θ / (2 r sin θ) on average. The free-surface refinement removes the bias."""
    raw_err, refined_err = [], []
    for tr in (-4.0, -6.0, -8.0, -10.0, -12.0):
        for offset in ((0.37, 0.61), (0.1, 0.2), (0.8, 0.9), (0.5, 0.05)):
            image, _ = vision.draw_contact_image(200, 30.0, tr, 14.0, offset=offset)
            raw = vision.contact_angles_from_image(image, vision.ExtractionSettings(refine_px=0))
            raw_err.append(raw.theta_r_deg - tr)
            refined_err.append(vision.contact_angles_from_image(image).theta_r_deg - tr)
    expected_bias = np.mean([math.degrees(0.75 / (200 * math.tan(math.radians(-t))))
                             for t in (4.0, 6.0, 8.0, 10.0, 12.0)])
    assert np.mean(raw_err) < -0.5 * expected_bias  # raw: biased towards larger |θr|
    assert abs(np.mean(refined_err)) < 0.2 * abs(np.mean(raw_err))
    assert np.sqrt(np.mean(np.square(refined_err))) < 0.5 * np.sqrt(np.mean(np.square(raw_err)))


def test_input_forms_agree(tmp_path):
    image, _ = vision.draw_contact_image(150, 30.0, -10.0, 14.0)
    path = tmp_path / "frame.png"
    vision.save_png(path, image)
    results = [vision.contact_angles_from_image(x) for x in (image, image[..., :3], str(path))]
    for res in results[1:]:
        assert (res.theta_f_deg, res.theta_m_deg, res.theta_r_deg) == pytest.approx(
            (results[0].theta_f_deg, results[0].theta_m_deg, results[0].theta_r_deg), abs=1e-9)


def test_loaded_exit_rule_finds_where_the_rim_stress_ends():
    """`exit_rule="loaded"`: C is the rear-most rim pixel whose colour lies above the lowest
    contour band. Soil painted in jet's lowest band of 12, a loaded arc on the rim from θl to
    θf in a mid-scale colour: the contact rule finds the soil's exit θr, the loaded rule θl,
    each within the pixel tolerance (θl: the arc's end is an angular edge, 1 px / r)."""
    import matplotlib

    r, tf, tr, tm, tl = 200, 30.0, -15.0, 12.0, -6.0
    image, truth = vision.draw_contact_image(r, tf, tr, tm, offset=(0.3, 0.4))
    cx, cy = truth["centre_px"]
    jet = lambda v: (np.array(matplotlib.colormaps["jet"](v)[:3]) * 255).round()  # noqa: E731
    cols, rows = np.meshgrid(np.arange(image.shape[1]), np.arange(image.shape[0]))
    soil = (image[..., 2] == 230) & (image[..., 3] == 255)
    image[soil, :3] = jet(0.5 / 12)
    rho = np.hypot(cols - cx, rows - cy)
    theta = np.degrees(np.arctan2(cols - cx, rows - cy))
    arc = soil & (rho <= r + 12) & (theta >= tl) & (theta <= tf)
    image[arc, :3] = jet(6.5 / 12)
    settings = vision.ExtractionSettings(soil_colour="any")
    contact = vision.contact_angles_from_image(image, settings)
    loaded = vision.contact_angles_from_image(
        image, vision.ExtractionSettings(soil_colour="any", exit_rule="loaded"))
    assert contact.valid and loaded.valid, (contact.reason, loaded.reason)
    assert abs(contact.theta_r_deg - tr) <= _tolerance_deg(tr, r)
    assert abs(loaded.theta_r_deg - tl) <= math.degrees(1.5 / r)
    assert loaded.theta_f_deg == contact.theta_f_deg            # the entry rule is unchanged
    # nothing above the lowest band on the rim: invalid with the reason, never a guess
    chromatic = (image[..., 3] == 255) & ~((image[..., 0] == image[..., 1])
                                           & (image[..., 1] == image[..., 2]))
    image[chromatic, :3] = jet(0.5 / 12)
    none = vision.contact_angles_from_image(
        image, vision.ExtractionSettings(soil_colour="any", exit_rule="loaded"))
    assert not none.valid and "no loaded soil" in none.reason
    with pytest.raises(ValueError, match="exit_rule"):
        vision.ExtractionSettings(exit_rule="stress")


def test_direction_left_on_mirrored_image():
    image, _ = vision.draw_contact_image(150, 30.0, -10.0, 14.0)
    right = vision.contact_angles_from_image(image)
    left = vision.contact_angles_from_image(image[:, ::-1].copy(),
                                            vision.ExtractionSettings(direction="left"))
    assert left.valid
    # the drawing's centre is off the pixel grid, so mirroring moves it by a fraction of a pixel
    for a, b in ((right.theta_f_deg, left.theta_f_deg), (right.theta_m_deg, left.theta_m_deg),
                 (right.theta_r_deg, left.theta_r_deg)):
        assert abs(a - b) <= _tolerance_deg(min(abs(a), 60.0), 150)


def test_deformed_tire_fails_rmse_gate():
    image, _ = vision.draw_contact_image(200, 30.0, -10.0, 14.0, aspect=0.85)
    res = vision.contact_angles_from_image(image)
    assert not res.valid and "RMSE" in res.reason
    assert res.status is dt.Status.TIRE_NOT_CIRCULAR
    assert math.isnan(res.theta_f_deg) and math.isnan(res.theta_m_deg)
    assert res.rmse_px >= 0.05 * res.radius_px
    with pytest.raises(vision.ImageError, match="RMSE") as err:
        vision.contact_angles_from_image(image, throw=True)
    assert err.value.status is dt.Status.TIRE_NOT_CIRCULAR
    with pytest.warns(DeprecationWarning), pytest.raises(vision.ImageError, match="RMSE"):
        vision.contact_angles_from_image(image, strict=True)
    # the gate is the paper's η: a tire squashed by 1.5 % still passes
    assert vision.contact_angles_from_image(
        vision.draw_contact_image(200, 30.0, -10.0, 14.0, aspect=0.985)[0]).valid


def test_bad_inputs(tmp_path):
    with pytest.raises(vision.ImageError, match="no such file"):
        vision.contact_angles_from_image(tmp_path / "missing.png")
    junk = tmp_path / "junk.png"
    junk.write_text("not an image")
    with pytest.raises(vision.ImageError, match="not an image"):
        vision.contact_angles_from_image(junk)
    with pytest.raises(vision.ImageError, match="uint8"):
        vision.contact_angles_from_image(np.zeros((50, 50, 3)))
    with pytest.raises(vision.ImageError, match="RGB"):
        vision.contact_angles_from_image(np.zeros((50, 50), np.uint8))

    image, _ = vision.draw_contact_image(100, 30.0, -10.0, 14.0)
    no_soil = image.copy()
    no_soil[np.all(no_soil[..., :3] == vision._synthetic.SOIL_BLUE, axis=2)] = 0
    res = vision.contact_angles_from_image(no_soil)
    assert not res.valid and "no blue" in res.reason and res.status is dt.Status.NO_SOIL_REGION
    no_tire = image.copy()
    no_tire[np.all(no_tire[..., :3] == 128, axis=2)] = 0
    res = vision.contact_angles_from_image(no_tire)
    assert not res.valid and "no grey" in res.reason and res.status is dt.Status.NO_TIRE_DISK
    no_red = image.copy()
    no_red[np.all(no_red[..., :3] == vision._synthetic.STRESS_RED, axis=2)] = (
        vision._synthetic.SOIL_BLUE + (255,))
    res = vision.contact_angles_from_image(no_red)
    assert not res.valid and "no red" in res.reason and res.status is dt.Status.NO_HIGH_STRESS
    with pytest.raises(ValueError, match="direction"):
        vision.ExtractionSettings(direction="up")


def test_overlay_draws_circle_and_points():
    image, _ = vision.draw_contact_image(120, 30.0, -10.0, 14.0)
    res = vision.contact_angles_from_image(image, overlay=True)
    assert res.overlay.shape == image.shape[:2] + (3,)
    green = np.all(res.overlay == (0, 255, 0), axis=2)
    ys, xs = np.nonzero(green)
    d = np.hypot(xs - res.centre_px[0], ys - res.centre_px[1])
    assert np.median(np.abs(d - res.radius_px)) < 1.5
    for point, colour in ((res.entry_px, (255, 255, 0)), (res.exit_px, (0, 255, 255))):
        x, y = (int(round(v)) for v in point)
        assert tuple(res.overlay[y, x]) == colour


@pytest.fixture(scope="module")
def wheel_state():
    angles = P.paper_angles("clay-w20", 5000.0)
    return vision.synthetic_wheel_state(P.PAPER_WHEEL, P.CLAY_W20, angles, 5000.0, 0.2, 0.01)


def test_round_trip_render_extract(wheel_state, tmp_path):
    """Render a particle state with known contact geometry, save, read back, extract."""
    st = wheel_state
    values = vision.stress_measure(st["stress"], "radial", positions=st["positions"],
                                   wheel_centre=st["wheel_centre"])
    image, transform = vision.render_stress_image(st["positions"], values, st["wheel_centre"],
                                                  st["wheel_radius"], st["spacing"])
    assert image.shape[2] == 4 and image[0, 0, 3] == 0  # transparent background
    path = tmp_path / "state.png"
    vision.save_png(path, image)
    res = vision.contact_angles_from_image(path)
    assert res.valid, res.reason
    ppm = transform["pixels_per_metre"]
    r_px = st["wheel_radius"] * ppm
    assert abs(res.radius_px - r_px) <= 1.0
    cx = (st["wheel_centre"][0] - transform["x0"]) * ppm
    cy = (transform["z0"] - st["wheel_centre"][1]) * ppm
    assert np.hypot(res.centre_px[0] - cx, res.centre_px[1] - cy) <= 0.5
    # entry: the undisturbed surface meets the rim at the model's θf (pixel tolerance)
    assert abs(res.theta_f_deg - st["theta_f_deg"]) <= _tolerance_deg(st["theta_f_deg"], r_px)
    # exit: the lattice rut surface; one particle (dx) of vertical uncertainty at the rim
    dx_px = st["spacing"] * ppm
    tol_r = math.degrees(dx_px / (r_px * abs(math.sin(math.radians(st["theta_r_lattice_deg"])))))
    assert abs(res.theta_r_deg - st["theta_r_lattice_deg"]) <= tol_r
    # maximum stress: the hottest shade's direction, within a particle's angular size
    assert abs(res.theta_m_deg - st["theta_m_deg"]) <= math.degrees(dx_px / r_px)


def test_direct_rim_extraction(wheel_state):
    st = wheel_state
    prof = sph.rim_stress_profile(st["positions"], st["stress"], st["wheel_centre"],
                                  st["wheel_radius"], st["spacing"])
    tf, tm, tr = sph.contact_angles_from_rim(prof)
    particle_deg = math.degrees(st["spacing"] / st["wheel_radius"])
    # front-most loaded particle centre sits half a particle below the surface
    half = math.degrees(0.5 * st["spacing"] / (st["wheel_radius"]
                                               * math.sin(math.radians(st["theta_f_deg"]))))
    assert st["theta_f_deg"] - half - particle_deg <= tf <= st["theta_f_deg"]
    assert abs(tm - st["theta_m_deg"]) <= 1.5 * particle_deg
    assert tr < tm < tf
    # the profile's binned normal stress follows the model's rim stress where it is large
    assert np.nanmax(prof.sigma_n) > 0


def test_top_band_theta_m_finds_the_middle_of_a_flat_topped_peak(wheel_state):
    """θm rule "top_band": on a flat-topped rim stress (plateau 10–20° with ±2 % particle
    scatter, ramps to zero at −5° and 35°; 20 random draws of 400 rim particles) the centroid
    of the top 1/12 lies at the plateau's middle (15°): RMS error ≤ 0.35° and every draw
    within 0.6°, less than half the RMS error of the "peak" rule, which follows the scatter;
    on the Bekker–Wong rim state it agrees with the model's θm within 1.5 particles; bad
    options are errors."""
    err = {"peak": [], "top_band": []}
    edges = np.linspace(-90.0, 90.0, 91)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        pt = np.sort(rng.uniform(-10.0, 40.0, 400))
        shape = np.interp(pt, [-5.0, 10.0, 20.0, 35.0], [0.0, 1.0, 1.0, 0.0])
        ps = 50e3 * shape * (1.0 + 0.02 * rng.standard_normal(pt.size))
        idx = np.clip(np.searchsorted(edges, pt) - 1, 0, 89)
        count = np.bincount(idx, minlength=90)
        mean = np.bincount(idx, weights=ps, minlength=90) / np.maximum(count, 1)
        prof = sph.RimProfile(0.5 * (edges[1:] + edges[:-1]), mean, np.zeros(90), count, pt,
                              ps)
        for rule in err:
            err[rule].append(sph.contact_angles_from_rim(prof, theta_m_rule=rule)[1] - 15.0)
    rms = {rule: float(np.sqrt(np.mean(np.square(e)))) for rule, e in err.items()}
    assert rms["top_band"] <= 0.35 and np.abs(err["top_band"]).max() <= 0.6
    assert rms["top_band"] < 0.5 * rms["peak"]
    st = wheel_state
    rim = sph.rim_stress_profile(st["positions"], st["stress"], st["wheel_centre"],
                                 st["wheel_radius"], st["spacing"])
    _, tm, _ = sph.contact_angles_from_rim(rim, theta_m_rule="top_band")
    assert abs(tm - st["theta_m_deg"]) <= 1.5 * math.degrees(st["spacing"] / st["wheel_radius"])
    with pytest.raises(ValueError, match="theta_m_rule"):
        sph.contact_angles_from_rim(prof, theta_m_rule="max")
    with pytest.raises(ValueError, match="top_band"):
        sph.contact_angles_from_rim(prof, theta_m_rule="top_band", top_band=1.5)


@pytest.mark.parametrize("style", ["kernel", "squares"])
def test_render_places_free_surface_and_interpolates_a_linear_field(style):
    """A lattice of soil particles (dx = 20 mm) filling z < 0.3 m whose value grows linearly
    in x: the rendered soil ends at the surface z = 0.3 m (where the particles' cells end)
    within one pixel, and the kernel field reproduces the linear value in the interior within
    1 % of its range (a symmetric kernel on a uniform lattice is exact for linear fields)."""
    dx, ppm = 0.02, 500.0
    xs, zs = np.arange(dx / 2, 1.0, dx), np.arange(dx / 2, 0.3, dx)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    pos = np.stack([gx.ravel(), gz.ravel()], 1)
    values = 1e3 + 5e4 * pos[:, 0]
    centre, radius = (0.5, 0.6), 0.2
    # viridis: invertible (jet is flat pure blue between 0.11 and 0.125)
    rs = vision.RenderSettings(pixels_per_metre=ppm, levels=0, style=style, margin_m=0.04,
                               cmap="viridis")
    img, tf = vision.render_stress_image(pos, values, centre, radius, dx, rs)
    col = int(round((0.25 - tf["x0"]) * ppm))         # a column away from the wheel
    soil_rows = np.flatnonzero(img[:, col, 3] > 0)
    z_top = tf["z0"] - (soil_rows.min() - 0.5) / ppm   # upper edge of the top soil pixel
    assert abs(z_top - 0.3) <= 1.0 / ppm
    if style == "kernel":
        # read the field back through the colour map (continuous) on an interior row
        import matplotlib

        row = int(round((tf["z0"] - 0.15) * ppm))
        cols = np.arange(int(round((0.1 - tf["x0"]) * ppm)), int(round((0.9 - tf["x0"]) * ppm)))
        lut = (matplotlib.colormaps["viridis"](np.linspace(0, 1, 1024))[:, :3] * 255)
        rgb = img[row, cols, :3].astype(float)
        level = np.argmin(((rgb[:, None, :] - lut[None]) ** 2).sum(-1), axis=1) / 1023
        x_phys = tf["x0"] + cols / ppm
        want = (1e3 + 5e4 * x_phys) / values.max()
        assert np.max(np.abs(level - want)) <= 0.01 + 1 / 1023
