"""Contact angles from a stress-contour image, as section 5.1 of the paper does it.

Pipeline (paper, section 5.1 and Figure 14):

1. soil: HSV blue interval (H 100–140, S 50–255, V 50–255), refined with Otsu, opened with a
   3×3 kernel, `cv2.findContours`, the largest region by area (filled);
2. tire: transparent pixels filled with black, HSV grey interval (S ≤ 60, V 30–220), refined with
   Otsu, edges of the largest grey region, `cv2.minEnclosingCircle` → centre O, radius r; the fit
   is accepted only if the RMSE of the edge points' distances to O about r is below η·r (η = 5 %);
3. contact points: the circle's rim band intersected with the soil mask; entry point A and exit
   point C (see :func:`contact_angles_from_image` for how the paper's wording is read);
4. maximum stress point B from the union of the two red HSV intervals;
5. angles: arccos of the unit vectors O→A, O→B, O→C against v0 = (0, 1) (image y points down),
   signed positive ahead of the vertical through O (eqs. 31–33 of the paper).

Image coordinates: x to the right, y downward, pixel centres at integer coordinates (OpenCV's
convention). Angles are returned in degrees, the model's sign convention (θr < 0 behind).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings

import cv2
import numpy as np

from .._angles import DegreeAngles
from .._errors import DiffterraError
from .._status import Status

__all__ = ["ExtractionSettings", "ImageAngles", "ImageError", "contact_angles_from_image"]


class ImageError(DiffterraError, ValueError):
    """The input is not an image this path can read (unreadable file, wrong shape or dtype),
    or, with `throw=True`, no valid contact in it: `status` the `Status` (None for an
    unreadable input)."""

    def __init__(self, message, status: Status | None = None):
        super().__init__(message)
        self.status = status


@dataclasses.dataclass(frozen=True)
class ExtractionSettings:
    """Thresholds of the image path; defaults are the paper's (section 5.1).

    HSV uses OpenCV's ranges: H in [0, 180], S and V in [0, 255].
    """

    blue_lower: tuple[int, int, int] = (100, 50, 50)   # soil (unloaded: blue)
    blue_upper: tuple[int, int, int] = (140, 255, 255)
    grey_s_max: int = 60                                # tire: low saturation …
    grey_v_range: tuple[int, int] = (30, 220)           # … and moderate brightness
    red1: tuple[tuple[int, int, int], tuple[int, int, int]] = ((0, 100, 100), (10, 255, 255))
    red2: tuple[tuple[int, int, int], tuple[int, int, int]] = ((160, 100, 100), (180, 255, 255))
    otsu: bool = True          # refine the S bounds with Otsu's split (see `_otsu_saturation`)
    rmse_tolerance: float = 0.05   # η: circle accepted when RMSE < η·r
    rim_band_px: float = 1.5   # contact band r < d ≤ r + band [px] intersected with the soil
    max_stress_rule: str = "peak"  # B: "peak": hottest shades of the red region nearest the
    #                                rim; "centroid": all of that region; "nearest": its pixels
    #                                within red_band_px of the rim
    red_band_px: float = 3.0   # ("nearest" rule) band above the red region's closest approach
    cmap: str = "jet"          # ("peak" rule) the image's colour map, to rank red shades
    refine_px: float = 6.0     # A, C: extrapolate the free surface over this length [px] to the
    #                            circle (0: the paper's raw extreme band pixel)
    direction: str = "right"   # travel direction in the image: "right" (+x) or "left"
    soil_colour: str = "blue"  # "blue": the paper's interval; "any": every opaque chromatic
    #                            pixel (S above Otsu's split, or ≥ blue_lower S without one)
    exit_rule: str = "contact"  # C: "contact": the rear-most soil pixel on the rim (paper);
    #                             "loaded": the rear-most one whose colour lies above
    #                             `loaded_level` of `cmap` (a stress threshold, as the direct
    #                             extraction's; no surface refinement)
    loaded_level: float = 1.0 / 12.0  # ("loaded") fraction of the colour scale: above the
    #                                  lowest of 12 contour bands
    min_area_px: int = 50      # smaller soil / tire regions count as absent

    def __post_init__(self):
        if self.max_stress_rule not in ("centroid", "nearest", "peak"):
            raise ValueError("max_stress_rule must be 'centroid' or 'nearest', got "
                             f"{self.max_stress_rule!r}")
        if self.soil_colour not in ("blue", "any"):
            raise ValueError(f"soil_colour must be 'blue' or 'any', got {self.soil_colour!r}")
        if self.exit_rule not in ("contact", "loaded"):
            raise ValueError(f"exit_rule must be 'contact' or 'loaded', got {self.exit_rule!r}")
        if not 0 <= self.loaded_level < 1:
            raise ValueError(f"loaded_level must be in [0, 1), got {self.loaded_level}")
        if self.direction not in ("right", "left"):
            raise ValueError(f"direction must be 'right' or 'left', got {self.direction!r}")
        if not 0 < self.rmse_tolerance < 1:
            raise ValueError(f"rmse_tolerance must be in (0, 1), got {self.rmse_tolerance}")
        if self.rim_band_px <= 0 or self.red_band_px <= 0:
            raise ValueError("rim_band_px and red_band_px must be positive")


@dataclasses.dataclass(frozen=True)
class ImageAngles(DegreeAngles):
    """Result of :func:`contact_angles_from_image`.

    Angles θf, θm, θr in radians (`theta_f_deg` etc. in degrees; NaN when not found), pixel
    quantities in image pixels (x right, y down).
    `valid` is False with a `reason` when the frame must be excluded (paper: a frame whose circle
    fit fails the RMSE gate is flagged and excluded); angles are then NaN, never a guess.
    `status`: the outcome as a `diffterra.Status` member (`CONVERGED` when valid, else the
    kind of exclusion: `NO_SOIL_REGION`, `TIRE_NOT_CIRCULAR`, ...).
    """

    theta_f: float
    theta_m: float
    theta_r: float
    centre_px: tuple[float, float]
    radius_px: float
    rmse_px: float
    valid: bool
    reason: str
    entry_px: tuple[float, float] | None = None        # A
    max_stress_px: tuple[float, float] | None = None   # B
    exit_px: tuple[float, float] | None = None         # C
    overlay: np.ndarray | None = dataclasses.field(default=None, repr=False)
    status: Status = Status.CONVERGED


_NAN = float("nan")


def load_image(image) -> np.ndarray:
    """RGBA uint8 array (H, W, 4) from a path or an RGB/RGBA uint8 array (alpha 255 if absent)."""
    if isinstance(image, (str, os.PathLike)):
        path = os.fspath(image)
        if not os.path.isfile(path):
            raise ImageError(f"{path}: no such file")
        raw = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ImageError(f"{path}: not an image OpenCV can read")
        if raw.ndim == 2:
            raw = cv2.cvtColor(raw, cv2.COLOR_GRAY2BGR)
        if raw.dtype != np.uint8:
            raise ImageError(f"{path}: {raw.dtype} image; an 8-bit PNG/JPEG is expected")
        code = cv2.COLOR_BGRA2RGBA if raw.shape[2] == 4 else cv2.COLOR_BGR2RGB
        array = cv2.cvtColor(raw, code)
    else:
        array = np.asarray(image)
        if array.dtype != np.uint8:
            raise ImageError(f"image array must be uint8, got {array.dtype}")
        if array.ndim != 3 or array.shape[2] not in (3, 4):
            raise ImageError("image array must be (H, W, 3) RGB or (H, W, 4) RGBA, got "
                             f"{array.shape}")
    if min(array.shape[:2]) < 8:
        raise ImageError(f"image of {array.shape[1]}×{array.shape[0]} px is too small")
    if array.shape[2] == 3:
        array = np.concatenate([array, np.full(array.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(array)


def _otsu_saturation(saturation: np.ndarray, opaque: np.ndarray) -> float | None:
    """Otsu's split of the saturation histogram of the opaque pixels, or None if not bimodal.

    The paper refines its fixed HSV intervals with Otsu's method. Read here as: the saturation
    of the opaque pixels separates chromatic (soil) from achromatic (tire) pixels; the soil mask
    keeps S above Otsu's split and the tire mask S at or below it, on top of the fixed intervals
    (bounds are only tightened, never widened). When the two Otsu classes' mean saturations are
    less than 50 apart (no grey and coloured populations), the split is not used.
    """
    hist = cv2.calcHist([saturation], [0], opaque, [256], [0, 256]).ravel()
    total = hist.sum()
    if total < 2:
        return None
    levels = np.arange(256.0)
    weight_low = np.cumsum(hist)            # pixels with S ≤ t
    sum_low = np.cumsum(hist * levels)
    weight_high = total - weight_low
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_low = sum_low / weight_low
        mean_high = (sum_low[-1] - sum_low) / weight_high
        between = weight_low * weight_high * (mean_low - mean_high) ** 2
    between = np.where((weight_low > 0) & (weight_high > 0), between, -1.0)
    t = int(np.argmax(between))
    if between[t] < 0 or mean_high[t] - mean_low[t] < 50:
        return None
    return float(t)


def _largest_region(mask: np.ndarray, min_area: int):
    """Filled mask and contour of the largest external contour of `mask` (None if too small)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None, None
    areas = [cv2.contourArea(c) for c in contours]
    best = int(np.argmax(areas))
    if areas[best] < min_area:
        return None, None
    filled = np.zeros_like(mask)
    cv2.drawContours(filled, contours, best, 255, thickness=cv2.FILLED)
    return filled, contours[best]


def _colormap_level(colours, cmap):
    """Position 0–255 on Matplotlib colour map `cmap` of each RGB colour (nearest LUT entry)."""
    import matplotlib

    lut = (matplotlib.colormaps[cmap](np.linspace(0, 1, 256))[:, :3] * 255).astype(float)
    d2 = ((colours[:, None, :].astype(float) - lut[None]) ** 2).sum(axis=2)
    return np.argmin(d2, axis=1)


def _nonzero_xy(mask, x_off=0, y_off=0):
    """x, y [px] (float) of the nonzero pixels of a uint8 mask, offset by the crop origin."""
    found = cv2.findNonZero(mask)
    if found is None:
        return np.zeros(0), np.zeros(0)
    found = found.reshape(-1, 2).astype(float)
    return found[:, 0] + x_off, found[:, 1] + y_off


def _angle_deg(point, centre, sign_x) -> float:
    """Signed angle [deg] of O→point against v0 = (0, 1) (down); positive ahead of O."""
    vx, vy = point[0] - centre[0], point[1] - centre[1]
    cosine = vy / math.hypot(vx, vy)
    angle = math.degrees(math.acos(max(-1.0, min(1.0, cosine))))
    return angle if vx * sign_x >= 0 else -angle


def contact_angles_from_image(image, settings: ExtractionSettings | None = None, *,
                              overlay: bool = False, throw: bool = False,
                              strict: bool | None = None) -> ImageAngles:
    """Entry, maximum-stress and exit angles θf, θm, θr [rad; `*_deg` in degrees] from a
    stress-contour image.

    **Arguments:**
    - `image`: a path (PNG with alpha, JPEG, …) or an RGB/RGBA uint8 array. The soil is coloured
      by stress on a blue-to-red map (blue unloaded, red highest), the wheel is a grey disk, the
      background transparent (or anything neither blue nor grey).
    - `settings`: thresholds, :class:`ExtractionSettings` (the paper's values by default).
    - `overlay`: also return an RGB image with the circle, O, A, B, C drawn (`result.overlay`).
    - `throw`: raise `ImageError` (its message the reason, `.status` the `Status`) instead
      of returning an invalid result (`valid=False`, `status`, `reason`), as `throw` does in
      `diffterra.solve`. Off by default: in a run's frames an invalid one is data (the paper
      excludes it from the means). `strict` is its former name (deprecated).

    **How the paper's point definitions are read (image y grows downward):**
    - Entry point A: "among the intersection points to the right of the wheel, the point with the
      maximum y-coordinate". In image coordinates the maximum y is the lowest point, which is the
      bottom of the contact arc, not its front end; the sentence holds in the usual upward y
      axis. So A is the intersection point ahead of O (x > x_O when travelling right) with the
      *smallest image y*: the highest point where soil touches the rim in front.
    - Exit point C: the intersection point with the smallest x (the rear-most one when travelling
      right; largest x when `direction="left"`).
    - Maximum-stress point B: the paper locates it at "the extreme pixel coordinates" of the red
      mask, without saying which extreme. Read as the red (highest-stress) region that comes
      closest to the rim, and within it the extreme shades (the highest stress: the colour
      map's top end, ranked by the nearest entry of `cmap`, within 2/256 of the hottest): B is
      the point of the circle in the direction of their centroid seen from O
      (`max_stress_rule="peak"`, default). `"centroid"` uses the whole red region: the rim
      stress falls off more slowly behind the peak than ahead of it, so that centroid sits
      behind θm (mean error 1.0° against 0.5° on the states of benchmarks/bench_vision.py);
      `"nearest"` (red pixels within `red_band_px` of the region's closest approach to the
      rim) follows the particle layout and scatters by a particle's angular size on particle
      renders.
    - Contact band: pixels with r < d ≤ r + `rim_band_px` (d the distance to O) that belong to the
      soil mask. The raw band pixel sits up to the band's width outside the rim, an angle error
      of about band·cos θ/(r·|sin θ|) where the surface meets the rim at a shallow angle θ; the
      refinement (`refine_px`) moves it onto the circle along the local free surface, leaving
      about 2 px/(r·|sin θ|) (rad) from the pixel rows and the fitted radius; the error
      shrinks as 1/r with resolution (tested).

    Returns an :class:`ImageAngles`; invalid (with the reason) when there is no blue region, no
    grey disk, the circle fails the RMSE gate, the soil does not touch the rim, or no red region.
    """
    if strict is not None:
        warnings.warn("contact_angles_from_image(strict=) is now throw=", DeprecationWarning,
                      stacklevel=2)
        throw = bool(strict)
    settings = settings or ExtractionSettings()
    rgba = load_image(image)
    # OpenCV calls rather than NumPy expressions throughout: several times faster per image
    _, opaque = cv2.threshold(cv2.extractChannel(rgba, 3), 127, 255, cv2.THRESH_BINARY)
    rgb = cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)
    rgb = cv2.bitwise_and(rgb, rgb, mask=opaque)  # transparent pixels → black (paper)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    s = cv2.extractChannel(hsv, 1)
    sign_x = 1.0 if settings.direction == "right" else -1.0
    kernel = np.ones((3, 3), np.uint8)

    def invalid(status, reason, centre=(_NAN, _NAN), radius=_NAN, rmse=_NAN):
        if throw:
            raise ImageError(reason, status)
        return ImageAngles(_NAN, _NAN, _NAN, centre, radius, rmse, False, reason,
                           overlay=rgb.copy() if overlay else None, status=status)

    split = _otsu_saturation(s, opaque) if settings.otsu else None

    # 1. soil
    if settings.soil_colour == "blue":
        blue = cv2.inRange(hsv, np.array(settings.blue_lower), np.array(settings.blue_upper))
    else:
        blue = cv2.inRange(hsv, np.array((0, settings.blue_lower[1], settings.blue_lower[2])),
                           np.array((180, 255, 255)))
    if split is not None:
        blue = cv2.bitwise_and(blue, cv2.inRange(s, int(split) + 1, 255))
    blue = cv2.morphologyEx(blue, cv2.MORPH_OPEN, kernel)
    soil, soil_contour = _largest_region(blue, settings.min_area_px)
    if soil is None:
        return invalid(Status.NO_SOIL_REGION, "no blue (soil) region: nothing in the HSV "
                       f"interval {settings.blue_lower}–{settings.blue_upper}")

    # 2. tire
    v_lo, v_hi = settings.grey_v_range
    s_hi = settings.grey_s_max if split is None else min(settings.grey_s_max, int(split))
    grey = cv2.inRange(hsv, np.array((0, 0, v_lo)), np.array((180, s_hi, v_hi)))
    grey = cv2.morphologyEx(grey, cv2.MORPH_OPEN, kernel)
    tire, _ = _largest_region(grey, settings.min_area_px)
    if tire is None:
        return invalid(Status.NO_TIRE_DISK, "no grey (tire) disk: nothing with S ≤ "
                       f"{settings.grey_s_max} and V in {settings.grey_v_range}")
    # edge pixels of the filled tire region (its inner boundary: pixels of the region itself;
    # Canny marks either side of a binary step and would bias r by up to one pixel)
    edges = cv2.morphologyEx(tire, cv2.MORPH_GRADIENT, kernel) & tire
    points = cv2.findNonZero(edges).reshape(-1, 2)
    xs, ys = points[:, 0].astype(float), points[:, 1].astype(float)
    points = points.astype(np.float32)
    (cx, cy), r = cv2.minEnclosingCircle(points)
    cx, cy, r = float(cx), float(cy), float(r)
    d = np.hypot(xs - cx, ys - cy)
    rmse = float(np.sqrt(np.mean((d - r) ** 2)))
    centre = (float(cx), float(cy))
    if not rmse < settings.rmse_tolerance * r:
        return invalid(Status.TIRE_NOT_CIRCULAR, f"tire is not circular: RMSE {rmse:.2f} px "
                       f"≥ η·r = {settings.rmse_tolerance * r:.2f} px "
                       f"(η = {settings.rmse_tolerance:g})", centre, float(r), rmse)

    # 3. contact points (computed in a box around the wheel: the image can be large)
    pad = int(math.ceil(1.5 * r + settings.rim_band_px + settings.refine_px + 2))
    x_lo, y_lo = max(0, int(cx) - pad), max(0, int(cy) - pad)
    x_hi, y_hi = min(rgb.shape[1], int(cx) + pad + 1), min(rgb.shape[0], int(cy) + pad + 1)
    box = (slice(y_lo, y_hi), slice(x_lo, x_hi))
    # candidate annulus drawn with sub-pixel precision, exact distances only on its pixels
    ring = np.zeros((y_hi - y_lo, x_hi - x_lo), np.uint8)
    o16 = (int(round((cx - x_lo) * 16)), int(round((cy - y_lo) * 16)))
    cv2.circle(ring, o16, int(math.ceil((r + settings.rim_band_px + 1) * 16)), 255, -1, shift=4)
    cv2.circle(ring, o16, int(math.floor(max(r - 1, 0) * 16)), 0, -1, shift=4)
    bx, by = _nonzero_xy(cv2.bitwise_and(ring, soil[box]), x_lo, y_lo)
    gap = np.hypot(bx - cx, by - cy) - r
    keep = (gap > 0) & (gap <= settings.rim_band_px)
    by, bx = by[keep], bx[keep]
    ahead = (bx - cx) * sign_x > 0
    if not ahead.any():
        return invalid(Status.NO_CONTACT_AHEAD,
                       "soil does not touch the rim ahead of the wheel centre", centre, float(r),
                       rmse)
    i_a = np.flatnonzero(ahead)[np.argmin(by[ahead])]
    if settings.exit_rule == "loaded":
        level = _colormap_level(rgb[by.astype(int), bx.astype(int)], settings.cmap) / 255.0
        loaded = np.flatnonzero(level > settings.loaded_level)
        if not loaded.size:
            return invalid(Status.NO_LOADED_RIM, "no loaded soil on the rim (every rim pixel "
                           f"in the lowest {settings.loaded_level:.3g} of the colour map)",
                           centre, float(r), rmse)
        i_c = loaded[np.argmin(bx[loaded] * sign_x)]
    else:
        i_c = np.argmin(bx * sign_x)
    entry, exit_ = (float(bx[i_a]), float(by[i_a])), (float(bx[i_c]), float(by[i_c]))
    if settings.refine_px > 0:
        surface = soil_contour.reshape(-1, 2).astype(float)
        entry = _refine_on_circle(entry, surface, soil, centre, r, settings)
        if settings.exit_rule == "contact":
            exit_ = _refine_on_circle(exit_, surface, soil, centre, r, settings)

    # 4. maximum-stress point
    hsv_box = hsv[box]
    red = (cv2.inRange(hsv_box, np.array(settings.red1[0]), np.array(settings.red1[1]))
           | cv2.inRange(hsv_box, np.array(settings.red2[0]), np.array(settings.red2[1])))
    rx, ry = _nonzero_xy(cv2.bitwise_and(red, opaque[box]), x_lo, y_lo)
    gap = np.hypot(rx - cx, ry - cy) - r
    outside = gap > 0
    if not outside.any():
        return invalid(Status.NO_HIGH_STRESS,
                       "no red (high-stress) region in the soil near the wheel", centre,
                       float(r), rmse)
    ry, rx, gap = ry[outside], rx[outside], gap[outside]
    if settings.max_stress_rule == "nearest":
        near = gap <= gap.min() + settings.red_band_px
        phi = np.arctan2(rx[near] - cx, ry[near] - cy)  # from v0 = (0, 1), +x positive
        mean_phi = math.atan2(np.sin(phi).mean(), np.cos(phi).mean())
    else:  # centroid of the red region that comes closest to the rim ("peak": of its hottest part)
        red_out = np.zeros_like(red)
        red_out[(ry - y_lo).astype(int), (rx - x_lo).astype(int)] = 255
        _, labels = cv2.connectedComponents(red_out, connectivity=8)
        label = labels[int(ry[np.argmin(gap)] - y_lo), int(rx[np.argmin(gap)] - x_lo)]
        mine = labels[(ry - y_lo).astype(int), (rx - x_lo).astype(int)] == label
        if settings.max_stress_rule == "peak":
            level = _colormap_level(rgb[ry[mine].astype(int), rx[mine].astype(int)],
                                    settings.cmap)
            hottest = np.flatnonzero(mine)[level >= level.max() - 2]
            mine = np.zeros_like(mine)
            mine[hottest] = True
        mean_phi = math.atan2(rx[mine].mean() - cx, ry[mine].mean() - cy)
    peak = (cx + r * math.sin(mean_phi), cy + r * math.cos(mean_phi))

    theta_f = _angle_deg(entry, centre, sign_x)
    theta_m = _angle_deg(peak, centre, sign_x)
    theta_r = _angle_deg(exit_, centre, sign_x)
    if not theta_r < theta_m < theta_f:
        # e.g. the soil behind the wheel is not blue, or not connected to the largest blue
        # region, so that "the smallest x" falls ahead of the stress peak
        return invalid(Status.POINTS_OUT_OF_ORDER, "contact points out of order (θr "
                       f"{theta_r:.1f}°, θm {theta_m:.1f}°, θf {theta_f:.1f}°, expected "
                       "θr < θm < θf): the soil next to the rim behind or ahead of the wheel "
                       "was not found in the soil mask (try soil_colour='any')", centre, r,
                       rmse)
    picture = _draw_overlay(rgb, centre, r, entry, peak, exit_) if overlay else None
    return ImageAngles(math.radians(theta_f), math.radians(theta_m), math.radians(theta_r),
                       centre, float(r), rmse, True, "", entry, peak, exit_, picture)


def _refine_on_circle(point, surface, soil, centre, r, settings):
    """Move a raw contact point onto the circle along the local free soil surface.

    The raw point is a band pixel up to `rim_band_px` outside the rim; where the surface meets
    the rim at a shallow angle (the rear of the wheel: θr of a few degrees) that radial offset is
    a large angle error, about band·cos θ / (r·sin θ). The soil contour points on the same
    side of the wheel, within 0.25·r of the point, whose distance outside the rim is between
    the band and the band + `refine_px`, trace the free surface next to the contact; a line
    fitted through them (`cv2.fitLine`, shifted half a pixel out to the soil's edge) is
    intersected with the circle, and the intersection nearest the raw point is the refined
    contact point. Kept raw when fewer than 3 surface points are found or the
    intersection is farther than the fitting window.
    """
    cx, cy = centre
    gap = np.hypot(surface[:, 0] - cx, surface[:, 1] - cy) - r
    near = np.hypot(surface[:, 0] - point[0], surface[:, 1] - point[1]) <= 0.25 * r
    side = np.sign(point[0] - cx)
    pick = ((gap > settings.rim_band_px + 0.5) & (gap <= settings.rim_band_px + settings.refine_px)
            & near & (np.sign(surface[:, 0] - cx) == side))
    if pick.sum() < 3:
        return point
    vx, vy, x0, y0 = (float(v) for v in cv2.fitLine(surface[pick].astype(np.float32),
                                                     cv2.DIST_L2, 0, 0.01, 0.01).ravel())
    # contour points are centres of the soil's boundary pixels; the soil's edge is half a pixel
    # further out: shift the line by 0.5 px away from the soil
    nx, ny = -vy, vx
    probe_x, probe_y = int(round(x0 + 3 * nx)), int(round(y0 + 3 * ny))
    inside = (0 <= probe_y < soil.shape[0] and 0 <= probe_x < soil.shape[1]
              and soil[probe_y, probe_x] > 0)
    sign = -1.0 if inside else 1.0
    x0, y0 = x0 + 0.5 * sign * nx, y0 + 0.5 * sign * ny
    # |p0 + t·u − O|² = r²  with |u| = 1
    fx, fy = x0 - cx, y0 - cy
    b = fx * vx + fy * vy
    disc = b * b - (fx * fx + fy * fy - r * r)
    if disc < 0:
        return point
    roots = (-b - math.sqrt(disc), -b + math.sqrt(disc))
    hits = [(x0 + t * vx, y0 + t * vy) for t in roots]
    best = min(hits, key=lambda p: math.hypot(p[0] - point[0], p[1] - point[1]))
    if math.hypot(best[0] - point[0], best[1] - point[1]) > 0.25 * r:
        return point
    return (float(best[0]), float(best[1]))


def _draw_overlay(rgb, centre, r, entry, peak, exit_):
    """RGB copy with the fitted circle, O, and A (entry), B (max stress), C (exit) drawn."""
    out = rgb.copy()
    to_int = lambda p: (int(round(p[0])), int(round(p[1])))  # noqa: E731
    o = to_int(centre)
    thick = max(1, int(round(r / 150)))
    cv2.circle(out, o, int(round(r)), (0, 255, 0), thick, cv2.LINE_8)
    cv2.circle(out, o, 2 * thick, (255, 255, 255), -1)
    for point, label, colour in ((entry, "A", (255, 255, 0)), (peak, "B", (255, 0, 255)),
                                 (exit_, "C", (0, 255, 255))):
        p = to_int(point)
        cv2.line(out, o, p, colour, thick, cv2.LINE_8)
        cv2.circle(out, p, 3 * thick, colour, -1)
        cv2.putText(out, label, (p[0] + 4 * thick, p[1] + 4 * thick), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4 * thick, colour, thick, cv2.LINE_AA)
    return out
