"""What a calibration runs: the `Plan` (static settings), the default and quick plans,
and the command line that runs a plan."""

from __future__ import annotations

import dataclasses

__all__ = ["Plan", "plan_for"]


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a calibration runs (static). Spacings [m], loads [N], slips [-], widths [m]."""

    soil: str = "clay-w20"
    wheel_spacing: float = 0.02
    wheel_speed: float = 0.5
    wheel_travel: float = 0.8
    cfl: float = 0.2               # time-step safety factor of the plate runs
    wheel_cfl: float = 0.2         # time-step safety factor of the wheel runs (the 3D plan:
    #                                `sph.WHEEL_RUN_DEFAULTS[3].cfl`)
    wheel_frames: int = 80         # 11.8 mm of travel per frame at the defaults
    wheel_snapshots: int = 32      # the last 32 frames' particle states, for the angles (θm
    #                                scatters 2–8° per frame: benchmarks/results/frames.md)
    loads: tuple = (5000.0, 7000.0)
    slips: tuple = (0.1, 0.2, 0.3, 0.4)
    heldout: tuple = ((6000.0, 0.08), (5000.0, 0.25), (7000.0, 0.15), (6000.0, 0.35))
    plate_widths: tuple = (0.1, 0.2)
    plate_spacing: float = 0.01
    plate_rate: float = 0.1
    plate_max_sinkage: float = 0.05
    image: bool = True
    quick: bool = False
    batch: bool | None = None      # the wheel sweep as one batched rollout (`sph.wheel_runs`;
    #                                None: on an accelerator only)
    free: str = "a0,a1,b0,kc,kphi,n"   # the joint fit's free parameters (`inverse.fit`)
    dim: int = 2                   # the wheel runs' dimension: 2 (plane strain) or 3
    float32: bool = False          # the wheel runs' precision (the 3D plan runs float32)
    wheel_mass_scale: float = 1.0  # 3D: the wheel runs' mass scaling (`sph.mass_scaled`; the
    #                                3D plan: the soil's, `sph.wheel_mass_scale`)
    wheel_max_travel: float | None = None  # travel until steady (`sph.wheel_travels`): a
    #                                run not steady after wheel_travel is rerun longer up to
    #                                this [m] (None: no rerun; the 3D plan: 2.5 m)

    def wheel_travels(self) -> tuple:
        """The (travel [m], frames) the plan's wheel runs try in turn until steady
        (`sph.wheel_travels`; one pair where the plan does not extend its runs)."""
        from ..sph._scenes import wheel_travels

        longest = self.wheel_travel if self.wheel_max_travel is None else self.wheel_max_travel
        return wheel_travels(self.wheel_travel, longest, self.wheel_frames)

    def wheel_settings(self, **change) -> dict:
        """The keyword arguments of `sph.wheel_run` / `sph.wheel_runs` for this plan's wheel
        runs (spacing, speed, travel, cfl, frames, snapshots; dim, float32, mass scaling and
        the longest travel for a 3D plan),
        with `change` applied (a changed travel is kept: no rerun until steady unless
        `max_travel` is changed too): the one place the benchmarks and tests take them from,
        so that they share the run cache."""
        kw = dict(spacing=self.wheel_spacing, speed=self.wheel_speed, travel=self.wheel_travel,
                  cfl=self.wheel_cfl, frames=self.wheel_frames, snapshots=self.wheel_snapshots)
        if self.dim != 2 or self.float32:
            kw.update(dim=self.dim, float32=self.float32)
        if self.wheel_mass_scale != 1.0:
            kw.update(mass_scale=self.wheel_mass_scale)
        if self.wheel_max_travel is not None and "travel" not in change:
            kw.update(max_travel=self.wheel_max_travel)   # a changed travel is kept
        kw.update(change)
        return kw


#: the 3D plan's wheel runs (`plan_for(dim=3)`): half the paper's 570 × 300 mm bin against
#: the symmetry plane at the 3D wheel test's default settings (`sph.WHEEL_RUN_DEFAULTS[3]`:
#: dx 30 mm, 0.222 m/s, 1.5 m in 60 frames, angles and heap over the last 16, CFL 0.3, the
#: soil's mass scaling (`sph.wheel_mass_scale`: × 8 on the 20 % clay, × 12 on the 15 %),
#: reruns up to 2.5 m of travel until steady; the reasons stated there) in float32: the
#: settings of benchmarks/results/wheel3d_grid.md and wheel3d_heldout.md, so the
#: calibration and those grids share their cached runs and `--summaries` reads their CSVs
def _plan_3d(soil):
    from ..sph._runs import _soil_of
    from ..sph._scenes import WHEEL_RUN_DEFAULTS, wheel_run_settings

    d = WHEEL_RUN_DEFAULTS[3]
    mass_scale = wheel_run_settings(3, _soil_of(soil)[1])["mass_scale"]
    return dict(dim=3, float32=True, wheel_spacing=d.spacing, wheel_speed=d.speed,
                wheel_travel=d.travel, wheel_frames=d.frames, wheel_snapshots=d.snapshots,
                wheel_mass_scale=mass_scale, wheel_max_travel=d.max_travel, wheel_cfl=d.cfl)


def plan_for(soil: str = "clay-w20", *, quick: bool = False, image: bool = True,
             dim: int = 2) -> Plan:
    """The default plan, or the coarse `quick` one (dx 40 mm wheels, 20 mm plates, 0.3 m of
    travel, CFL 0.3, two held-out runs): about 2.5 minutes on 2 cores, for CI. `dim=3`: the
    wheel runs in 3D (`sph.WHEEL_RUN_DEFAULTS[3]` in float32; the quick form stays 2D)."""
    if dim not in (2, 3):
        raise ValueError(f"dim={dim!r}: the wheel runs are 2D (plane strain) or 3D")
    if not quick:
        return Plan(soil=soil, image=image, **(_plan_3d(soil) if dim == 3 else {}))
    if dim == 3:
        raise ValueError("the quick plan is 2D (a 3D wheel run takes minutes, not seconds)")
    return Plan(soil=soil, wheel_spacing=0.04, wheel_speed=0.5, wheel_travel=0.3, cfl=0.3,
                wheel_cfl=0.3, wheel_frames=20, wheel_snapshots=5,
                heldout=((6000.0, 0.08), (6000.0, 0.25)),
                plate_spacing=0.02, plate_max_sinkage=0.04, image=image, quick=True)


def _command(plan: dict) -> str:
    """The command line that runs `plan` (a `Plan` as a dict)."""
    dim = plan.get("dim", 2)
    default = plan_for(plan["soil"], quick=plan["quick"], dim=dim)
    return (f"python -m diffterra.calibrate --soil {plan['soil']}"
            + (" --quick" if plan["quick"] else "")
            + (" --dim 3" if dim == 3 else "")
            + (f" --wheel-spacing {plan['wheel_spacing']:g}"
               if plan["wheel_spacing"] != default.wheel_spacing else "")
            + (f" --free {plan['free']}" if plan["free"] != Plan.free else ""))
