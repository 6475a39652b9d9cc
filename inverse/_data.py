"""Observations for the inversion: single-wheel rows and plate pressure–sinkage curves.

SI units inside (m, N, N·m, Pa, rad); the CSV files carry angles in degrees because that is what
people read off images. A missing value is NaN.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os

import numpy as np

from diffterra._errors import DiffterraError

#: Observed quantities of a wheel row, in the order the residual vector stacks them.
QUANTITIES = ("sinkage", "drawbar_pull", "torque", "theta_f", "theta_m", "theta_r")
#: Units of each quantity (SI).
UNITS = {"sinkage": "m", "drawbar_pull": "N", "torque": "N·m", "theta_f": "rad",
         "theta_m": "rad", "theta_r": "rad", "pressure": "Pa"}

#: CSV column of each quantity (angles in degrees).
OBS_COLUMNS = {"sinkage": "sinkage_m", "drawbar_pull": "drawbar_pull_N", "torque": "torque_Nm",
               "theta_f": "theta_f_deg", "theta_m": "theta_m_deg", "theta_r": "theta_r_deg"}
OBS_REQUIRED = ("load_N", "slip")
OBS_OPTIONAL = ("wheel_radius_m", "wheel_width_m", "group")
PLATE_COLUMNS = ("plate_width_m", "sinkage_m", "pressure_Pa")


class DataError(DiffterraError, ValueError):
    """Bad input data. `str(err)` is one line naming the file, line and column."""

    def __init__(self, message, *, file=None, line=None, column=None):
        self.file, self.line, self.column, self.reason = file, line, column, message
        where = ", ".join(str(x) for x in (file, None if line is None else f"line {line}",
                                           None if not column else f"column {column!r}")
                          if x is not None)
        super().__init__(f"{where}: {message}" if where else message)


@dataclasses.dataclass(frozen=True)
class Observations:
    """Steady-state single-wheel observations, one row per operating point (SI units).

    - `load` [N], `slip` [-] (eq. 2, in (−1, 1]);
    - `sinkage` [m], `drawbar_pull` [N], `torque` [N·m], `theta_f`, `theta_m`, `theta_r` [rad]:
      any subset, NaN where not observed;
    - `wheel_radius`, `wheel_width` [m] per row; `group`: a label per row (plots, tables and
      the per-group linear fit); `line`: the CSV line of each row (for messages), or the row
      index + 1 when built in code.
    """

    load: np.ndarray
    slip: np.ndarray
    wheel_radius: np.ndarray
    wheel_width: np.ndarray
    sinkage: np.ndarray
    drawbar_pull: np.ndarray
    torque: np.ndarray
    theta_f: np.ndarray
    theta_m: np.ndarray
    theta_r: np.ndarray
    group: np.ndarray
    line: np.ndarray
    source: str = "<arrays>"

    @classmethod
    def create(cls, load, slip, *, wheel=None, wheel_radius=None, wheel_width=None,
               sinkage=None, drawbar_pull=None, torque=None, theta_f=None, theta_m=None,
               theta_r=None, group=None, source="<arrays>") -> Observations:
        """Build and validate observations from arrays (angles in rad; None = not observed).

        The wheel comes from `wheel` (a `diffterra.Wheel`) or `wheel_radius`/`wheel_width`
        (scalars or per row).
        """
        load = np.atleast_1d(np.asarray(load, float))
        slip = np.broadcast_to(np.asarray(slip, float), load.shape).copy()
        n = load.shape[0]
        if wheel is not None:
            wheel_radius = wheel.radius if wheel_radius is None else wheel_radius
            wheel_width = wheel.width if wheel_width is None else wheel_width
        if wheel_radius is None or wheel_width is None:
            raise DataError("the wheel radius and width are needed (a `wheel`, or "
                            "wheel_radius/wheel_width)", file=source)

        def col(x):
            if x is None:
                return np.full(n, np.nan)
            return np.broadcast_to(np.asarray(x, float), (n,)).copy()

        values = {q: col(v) for q, v in zip(QUANTITIES, (sinkage, drawbar_pull, torque,
                                                          theta_f, theta_m, theta_r))}
        obs = cls(load=load, slip=slip, wheel_radius=col(wheel_radius),
                  wheel_width=col(wheel_width), **values,
                  group=np.broadcast_to(np.asarray("" if group is None else group, object),
                                        (n,)).copy(),
                  line=np.arange(1, n + 1), source=source)
        obs.validate()
        return obs

    def __len__(self):
        return self.load.shape[0]

    def observed(self, quantity) -> np.ndarray:
        """Mask of rows where `quantity` was observed."""
        return np.isfinite(getattr(self, quantity))

    def count(self) -> int:
        """Number of observed values (over all quantities)."""
        return int(sum(self.observed(q).sum() for q in QUANTITIES))

    def subset(self, mask) -> Observations:
        """The rows where `mask` is true."""
        mask = np.asarray(mask)
        return dataclasses.replace(self, **{f.name: getattr(self, f.name)[mask]
                                            for f in dataclasses.fields(self)
                                            if f.name != "source"})

    def widths(self) -> np.ndarray:
        return np.unique(self.wheel_width)

    def validate(self):
        """Raise `DataError` (naming the row's line and column) for out-of-domain values."""
        def bad(mask, column, message):
            idx = np.flatnonzero(mask)
            if idx.size:
                raise DataError(message.format(self_value(column, idx[0])), file=self.source,
                                line=int(self.line[idx[0]]), column=column)

        def self_value(column, i):
            return {"load_N": self.load, "slip": self.slip, "wheel_radius_m": self.wheel_radius,
                    "wheel_width_m": self.wheel_width, "sinkage_m": self.sinkage}[column][i]

        if len(self) == 0:
            raise DataError("no observation rows", file=self.source)
        bad(~np.isfinite(self.load), "load_N", "load is missing or not finite ({})")
        bad(self.load <= 0, "load_N", "load must be positive, got {} N")
        bad(~np.isfinite(self.slip), "slip", "slip is missing or not finite ({})")
        bad((self.slip <= -1) | (self.slip > 1), "slip", "slip must lie in (-1, 1], got {}")
        bad(~(self.wheel_radius > 0), "wheel_radius_m",
            "wheel radius must be positive, got {} m (give it per row or with --wheel-radius)")
        bad(~(self.wheel_width > 0), "wheel_width_m",
            "wheel width must be positive, got {} m (give it per row or with --wheel-width)")
        bad(self.sinkage < 0, "sinkage_m", "sinkage must be >= 0, got {} m")
        bad(self.sinkage >= self.wheel_radius, "sinkage_m",
            "sinkage must be below the wheel radius, got {} m")
        for q in QUANTITIES:
            v = getattr(self, q)
            bad(np.isinf(v), OBS_COLUMNS[q], "value is infinite")


@dataclasses.dataclass(frozen=True)
class PlateCurves:
    """Plate pressure–sinkage points p(z) = (kc/b + kφ) z^n (eq. 1), SI units.

    - `width`: b [m], the smaller dimension of the plate (for a circular plate its radius, as
      in Bekker's bevameter practice; for a strip plate in plane strain its width);
    - `sinkage`: z [m]; `pressure`: p [Pa]; `line`: CSV line per point.
    """

    width: np.ndarray
    sinkage: np.ndarray
    pressure: np.ndarray
    line: np.ndarray
    source: str = "<arrays>"

    @classmethod
    def create(cls, width, sinkage, pressure, source="<arrays>") -> PlateCurves:
        sinkage = np.atleast_1d(np.asarray(sinkage, float))
        width = np.broadcast_to(np.asarray(width, float), sinkage.shape).copy()
        pressure = np.broadcast_to(np.asarray(pressure, float), sinkage.shape).copy()
        plates = cls(width, sinkage, pressure, np.arange(1, sinkage.size + 1), source)
        plates.validate()
        return plates

    def __len__(self):
        return self.sinkage.shape[0]

    def widths(self) -> np.ndarray:
        return np.unique(self.width)

    def validate(self):
        for column, values, message in (
                ("plate_width_m", self.width, "plate width must be positive, got {} m"),
                ("sinkage_m", self.sinkage, "plate sinkage must be positive, got {} m"),
                ("pressure_Pa", self.pressure, "plate pressure must be positive, got {} Pa")):
            idx = np.flatnonzero(~(values > 0) | ~np.isfinite(values))
            if idx.size:
                raise DataError(message.format(values[idx[0]]), file=self.source,
                                line=int(self.line[idx[0]]), column=column)


# ---------------------------------------------------------------------------------------------
# CSV


def _read_table(path, required, optional):
    """Rows of a CSV file as dicts, with the file's line numbers; clear errors for bad files."""
    name = os.fspath(path)
    try:
        with open(name, newline="", encoding="utf-8-sig") as f:
            text = f.read()
    except OSError as err:
        raise DataError(f"cannot read file: {err.strerror or err}", file=name) from None
    except UnicodeDecodeError:
        raise DataError("not a UTF-8 text (CSV) file", file=name) from None
    lines = text.splitlines()
    reader = csv.reader(lines)
    header, header_line = None, 0
    for lineno, cells in enumerate(reader, start=1):
        if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#"):
            header, header_line = [c.strip() for c in cells], lineno
            break
    if header is None:
        raise DataError("empty file: no header row", file=name)
    for column in required:
        if column not in header:
            raise DataError(f"missing required column {column!r} (header has: "
                            f"{', '.join(header)})", file=name, line=header_line, column=column)
    known = set(required) | set(optional)
    unknown = [c for c in header if c not in known]
    if unknown:
        raise DataError(f"unknown column {unknown[0]!r}; expected columns: "
                        f"{', '.join(list(required) + list(optional))}", file=name,
                        line=header_line, column=unknown[0])
    rows = []
    for lineno, cells in enumerate(csv.reader(lines[header_line:]), start=header_line + 1):
        if not cells or not any(c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
            continue
        if len(cells) != len(header):
            raise DataError(f"expected {len(header)} cells, found {len(cells)}", file=name,
                            line=lineno)
        rows.append((lineno, dict(zip(header, (c.strip() for c in cells)))))
    if not rows:
        raise DataError("no data rows after the header", file=name)
    return rows


def _number(text, *, file, line, column, required):
    if text == "" or text.lower() in ("nan", "na", "n/a"):
        if required:
            raise DataError("missing value", file=file, line=line, column=column)
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DataError(f"not a number: {text!r}", file=file, line=line, column=column) from None
    if not math.isfinite(value):
        raise DataError(f"not a finite number: {text!r}", file=file, line=line, column=column)
    return value


def read_observations(path, *, wheel_radius=None, wheel_width=None) -> Observations:
    """Read single-wheel observations from CSV.

    Columns: `load_N, slip` (required), any of `sinkage_m, drawbar_pull_N, torque_Nm,
    theta_f_deg, theta_m_deg, theta_r_deg` (empty cell = not observed), optional
    `wheel_radius_m, wheel_width_m, group`. `wheel_radius` / `wheel_width` [m] fill rows (or a
    whole file) without the per-row columns. Lines starting with '#' are comments.
    """
    name = os.fspath(path)
    columns = tuple(OBS_COLUMNS.values())
    rows = _read_table(name, OBS_REQUIRED, columns + OBS_OPTIONAL)
    header = rows[0][1].keys()
    if not any(c in header for c in columns):
        raise DataError(f"no observed quantity: give at least one of {', '.join(columns)}",
                        file=name, line=rows[0][0] - 1)
    out = {k: [] for k in ("load", "slip", "wheel_radius", "wheel_width", *QUANTITIES)}
    groups, lines = [], []
    for lineno, row in rows:
        def num(column, required=False, default=math.nan, _row=row, _line=lineno):
            if column not in _row:
                return default
            return _number(_row[column], file=name, line=_line, column=column,
                           required=required)

        out["load"].append(num("load_N", True))
        out["slip"].append(num("slip", True))
        for key, column, default in (("wheel_radius", "wheel_radius_m", wheel_radius),
                                     ("wheel_width", "wheel_width_m", wheel_width)):
            value = num(column)
            if math.isnan(value):
                if default is None:
                    raise DataError(f"no {key.replace('_', ' ')}: add a {column} column or "
                                    f"pass --{key.replace('_', '-')}", file=name, line=lineno,
                                    column=column)
                value = float(default)
            out[key].append(value)
        for q, column in OBS_COLUMNS.items():
            value = num(column)
            out[q].append(math.radians(value) if q.startswith("theta") else value)
        groups.append(row.get("group", ""))
        lines.append(lineno)
    arrays = {k: np.asarray(v, float) for k, v in out.items()}
    obs = Observations(**arrays, group=np.asarray(groups, object), line=np.asarray(lines),
                       source=name)
    obs.validate()
    return obs


def read_plates(path) -> PlateCurves:
    """Read plate pressure–sinkage points from CSV: `plate_width_m, sinkage_m, pressure_Pa`."""
    name = os.fspath(path)
    rows = _read_table(name, PLATE_COLUMNS, ())
    vals = {c: [] for c in PLATE_COLUMNS}
    for lineno, row in rows:
        for c in PLATE_COLUMNS:
            vals[c].append(_number(row[c], file=name, line=lineno, column=c, required=True))
    plates = PlateCurves(*(np.asarray(vals[c], float) for c in PLATE_COLUMNS),
                         line=np.asarray([r[0] for r in rows]), source=name)
    plates.validate()
    return plates


def write_observations(path, obs: Observations, *, digits=10):
    """Write observations as CSV in the columns `read_observations` reads (angles in deg)."""
    header = ["load_N", "slip", *OBS_COLUMNS.values(), "wheel_radius_m", "wheel_width_m",
              "group"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(len(obs)):
            row = [obs.load[i], obs.slip[i]]
            for q in QUANTITIES:
                v = getattr(obs, q)[i]
                v = math.degrees(v) if q.startswith("theta") else v
                row.append("" if not math.isfinite(v) else v)
            row += [obs.wheel_radius[i], obs.wheel_width[i]]
            w.writerow([f"{v:.{digits}g}" if isinstance(v, float) else v for v in row]
                       + [obs.group[i]])


def write_plates(path, plates: PlateCurves, *, digits=10):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(PLATE_COLUMNS)
        for i in range(len(plates)):
            w.writerow([f"{v:.{digits}g}" for v in (plates.width[i], plates.sinkage[i],
                                                    plates.pressure[i])])
