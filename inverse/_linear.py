"""The paper's baseline (section 5.3): straight-line fits of the contact-angle ratios, and
Bekker's classical regression of plate curves for kc, kφ, n.

- eq. (29): θm/θf = a0 + a1 s, a0 and a1 by ordinary least squares over the rows, with R²;
- eq. (30): b1 = 0 and b0 = θr/θf, taken as the mean ratio over the rows;
- plates (eq. 1): per plate width, log p = log k_b + n_b log z; n = mean of n_b; then
  k_b = kc/b + kφ by a straight line in 1/b (needs two widths).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._data import Observations, PlateCurves


@dataclasses.dataclass(frozen=True)
class LinearFit:
    """Result of `linear_fit` (SI).

    - `params`: a0, a1, b0, b1 (= 0) and, with plates, kc, kphi, n (NaN where not fitted);
    - `r2`: "theta_m_ratio" (eq. 29's R²), "plates" (the log–log fits' smallest R²);
    - `b0_std`: scatter of θr/θf about b0; `groups`: per-group a0, a1, b0, r2 when `by_group`;
    - `warnings`: plain-language list.
    """

    params: dict
    r2: dict
    b0_std: float
    groups: dict
    warnings: list

    def to_json(self) -> dict:
        num = lambda x: None if not math.isfinite(float(x)) else float(x)  # noqa: E731
        return {"params": {k: num(v) for k, v in self.params.items()},
                "r2": {k: num(v) for k, v in self.r2.items()}, "b0_std": num(self.b0_std),
                "groups": {g: {k: num(v) for k, v in d.items()} for g, d in self.groups.items()},
                "warnings": list(self.warnings)}


def _line(x, y):
    """Least-squares line y = c0 + c1 x with R² (NaN when x does not vary)."""
    if x.size < 2 or np.ptp(x) == 0:
        return math.nan, math.nan, math.nan
    c1, c0 = np.polyfit(x, y, 1)
    ss_res = float(np.sum((y - (c0 + c1 * x)) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    return float(c0), float(c1), r2


def _angle_fit(slip, theta_f, theta_m, theta_r):
    ok_m = np.isfinite(theta_f) & np.isfinite(theta_m) & (theta_f > 0)
    ok_r = np.isfinite(theta_f) & np.isfinite(theta_r) & (theta_f > 0)
    a0, a1, r2 = _line(slip[ok_m], theta_m[ok_m] / theta_f[ok_m])
    ratio_r = theta_r[ok_r] / theta_f[ok_r]
    b0 = float(ratio_r.mean()) if ratio_r.size else math.nan
    b0_std = float(ratio_r.std(ddof=1)) if ratio_r.size > 1 else math.nan
    return {"a0": a0, "a1": a1, "b0": b0, "b1": 0.0, "r2": r2}, b0_std, int(ok_m.sum())


def plate_regression(plates: PlateCurves):
    """Bekker's plate-curve procedure: (kc, kφ, n, smallest R², warnings)."""
    warnings = []
    widths = plates.widths()
    ns, ks, r2s = [], [], []
    for b in widths:
        sel = plates.width == b
        if sel.sum() < 2:
            warnings.append(f"plate width {b:g} m has fewer than two points; skipped")
            continue
        log_k, n_b, r2 = _line(np.log(plates.sinkage[sel]), np.log(plates.pressure[sel]))
        ns.append(n_b)
        ks.append(math.exp(log_k))
        r2s.append(r2)
    n = float(np.mean(ns)) if ns else math.nan
    if len(ks) >= 2:
        # with the common n, refit each k_b so that all curves share the exponent
        ks = [float(np.exp(np.mean(np.log(plates.pressure[plates.width == b])
                                   - n * np.log(plates.sinkage[plates.width == b]))))
              for b in widths if (plates.width == b).sum() >= 2]
        bs = np.array([b for b in widths if (plates.width == b).sum() >= 2])
        kphi, kc, _ = _line(1.0 / bs, np.asarray(ks))
    else:
        kc = kphi = math.nan
        warnings.append("plate curves at two or more widths are needed to separate kc and kphi "
                        "(eq. 1); only n and kc/b + kphi at one width are determined")
    return kc, kphi, n, (min(r2s) if r2s else math.nan), warnings


def linear_fit(observations: Observations, plates: PlateCurves | None = None, *,
               by_group: bool = False) -> LinearFit:
    """The paper's fit: eqs. (29)–(30) on the observed angles, and the plate regression.

    Rows need θf with θm (for a0, a1) and θr (for b0). With `by_group`, a0, a1, b0 are also
    fitted per `group` label (the paper fits each load and moisture separately).
    """
    obs = observations
    angles, b0_std, used = _angle_fit(obs.slip, obs.theta_f, obs.theta_m, obs.theta_r)
    warnings = []
    if used < 2 or not math.isfinite(angles["a0"]):
        warnings.append("eq. (29) needs θf and θm at two or more different slips; a0, a1 not "
                        "determined")
    params = {k: angles[k] for k in ("a0", "a1", "b0", "b1")}
    r2 = {"theta_m_ratio": angles["r2"]}
    if plates is not None:
        kc, kphi, n, r2_plates, w = plate_regression(plates)
        params.update(kc=kc, kphi=kphi, n=n)
        r2["plates"] = r2_plates
        warnings += w
    else:
        params.update(kc=math.nan, kphi=math.nan, n=math.nan)
        warnings.append("no plate curves: kc, kphi, n are not fitted by the linear method (the "
                        "paper takes them from plate tests)")
    groups = {}
    if by_group:
        for g in sorted(set(obs.group)):
            sel = obs.group == g
            res, _, _ = _angle_fit(obs.slip[sel], obs.theta_f[sel], obs.theta_m[sel],
                                   obs.theta_r[sel])
            groups[str(g)] = res
    return LinearFit(params=params, r2=r2, b0_std=b0_std, groups=groups, warnings=warnings)
