"""Rollouts: `run(scene, ...)` advances a scene frame by frame (a jitted `lax.scan` per frame),
checks the failure flags after each frame, records the time series and shows a progress bar;
`run_batch` advances scenes that share a configuration in one vmapped call."""

from __future__ import annotations

import dataclasses
import functools
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import DiffterraError
from ._material import SPHSoil
from ._scenes import Scene
from ._solver import Config, State, advance, describe_flags, flag_statuses

__all__ = ["SPHError", "run", "run_batch"]


class SPHError(DiffterraError, RuntimeError):
    """A run stopped: blow-up, particles escaping, neighbour overflow (message names the step).
    `statuses`: the failure flags as `diffterra.Status` members; `flags`: their bits
    (`sph.FLAGS`)."""

    def __init__(self, message, flags: int = 0):
        super().__init__(message)
        self.flags = int(flags)
        self.statuses = flag_statuses(self.flags)


def _progress(done, total, t0, label):
    frac = done / total
    bar = "#" * int(30 * frac)
    elapsed = time.perf_counter() - t0
    eta = elapsed / frac - elapsed if frac > 0 else float("nan")
    sys.stderr.write(f"\r{label} [{bar:<30}] {100 * frac:5.1f}%  {elapsed:6.1f} s  "
                     f"eta {eta:6.1f} s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


_SERIES_KEYS = ("t", "centre", "velocity", "omega", "force", "moment", "mean_force",
                "mean_moment")


def _frame_start(state: State) -> State:
    """`state` with the body's impulses zeroed: the frame's integrals start here."""
    b = state.body
    return dataclasses.replace(state, body=dataclasses.replace(
        b, impulse=jnp.zeros_like(b.impulse), angular_impulse=jnp.zeros_like(b.angular_impulse)))


def _frame_row(state: State, duration: float):
    """The series values of one frame of `duration` [s], in `_SERIES_KEYS` order (batched
    states: per run): the end-of-frame values and the frame's mean force and moment (the
    impulses since `_frame_start` over the duration)."""
    b = state.body
    return (state.t, b.centre, b.velocity, b.omega, b.force, b.moment, b.impulse / duration,
            b.angular_impulse / duration)


def _frame_steps(cfg: Config, duration: float, frames: int):
    """(steps per frame, number of frames): whole neighbour-rebuild chunks covering
    `duration` [s] in about `frames` frames."""
    per = cfg.rebuild_every
    steps_total = max(per, int(round(duration / cfg.dt / per)) * per)
    steps_frame = max(per, (steps_total // frames) // per * per)
    return steps_frame, max(1, steps_total // steps_frame)


def _check_flags(state, frame, steps_frame, where):
    """Raise `SPHError` naming the steps of `frame`, `where(i)` (i: the first failing run of a
    batch, 0 for a single run) and the flags' causes, if any run's failure flags are set."""
    flags = np.atleast_1d(np.asarray(jax.device_get(jax.lax.stop_gradient(state.flags))))
    if flags.any():
        i = int(np.flatnonzero(flags)[0])
        first = frame * steps_frame
        raise SPHError(f"SPH run stopped between steps {first} and {first + steps_frame} "
                       f"{where(i)}: {describe_flags(int(flags[i]))}", int(flags[i]))


def run(scene: Scene, duration: float, *, frames: int = 50, progress: bool = False,
        soil: SPHSoil | None = None, keep_states: bool = False, checkpoint: bool = True,
        throw: bool = True):
    """Advance `scene` by `duration` [s] in `frames` frames; returns (final state, series).

    `series`: dict of per-frame arrays: t [s], centre (frames, 2) [m], velocity [m/s], omega
    [rad/s], force (frames, 2) [N/m] and moment [N·m/m] on the body (per unit width) at the
    frame's last step, mean_force and mean_moment their means over the frame's steps, plus
    `states` if `keep_states` (3D: (frames, 3) vectors, the whole body's N and N·m). Raises
    `SPHError` naming the frame's step range and the cause when a failure flag is raised;
    with `throw=False` the run stops after that frame instead and returns it with the frames
    so far (the state's `flags` hold the cause, `SPHError(..., flags).statuses` reads them).
    `soil` overrides the scene's (for derivatives)."""
    cfg = scene.cfg
    soil = scene.soil if soil is None else soil
    steps_frame, n_frames = _frame_steps(cfg, duration, frames)
    state = scene.state
    rows = {k: [] for k in _SERIES_KEYS}
    states = []
    t0 = time.perf_counter()
    frame_s = steps_frame * cfg.dt
    for k in range(n_frames):
        state = advance(_frame_start(state), soil, cfg, steps_frame, checkpoint)
        try:
            _check_flags(state, k, steps_frame,
                         lambda i: f"(t ≤ {float(jax.lax.stop_gradient(state.t)):.4f} s)")
        except SPHError:
            if throw:
                raise
            failed = True
        else:
            failed = False
        for key, val in zip(_SERIES_KEYS, _frame_row(state, frame_s)):
            rows[key].append(val)
        if keep_states:
            states.append(state)
        if progress:
            _progress(k + 1, n_frames, t0, scene.meta["kind"])
        if failed:
            if progress:
                sys.stderr.write("\n")
            break
    series = {k: jnp.stack(v) for k, v in rows.items()}
    if keep_states:
        series["states"] = states
    return state, series


@functools.partial(jax.jit, static_argnames=("cfg", "n_steps", "checkpoint"))
def _advance_batch(states, soils, cfg, n_steps, checkpoint):
    # vmapped, a rebuild's condition would be per run and XLA would rebuild every step:
    # batches keep the fixed schedule (flag 16 tells if it is too long)
    cfg = dataclasses.replace(cfg, adaptive_rebuild=False)
    return jax.vmap(lambda st, so: advance(st, so, cfg, n_steps, checkpoint))(states, soils)


def _stack(trees):
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *trees)


def _batch_sharding(n: int):
    """A NamedSharding that splits a leading batch axis of `n` over the devices, or None
    (one device, or a count that does not divide `n`)."""
    devices = jax.devices()
    if len(devices) < 2 or n % len(devices):
        return None
    mesh = jax.sharding.Mesh(np.array(devices), ("batch",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))


def run_batch(scenes, duration: float, *, frames: int = 50, progress: bool = False,
              keep_last: int = 0, checkpoint: bool = True, labels=None):
    """Advance several scenes together: one vmapped call per frame instead of one run each.

    The scenes must share one `Config` (same scene, spacing, bin and time step: a load and slip
    sweep of `wheel_test` at one speed does, see its time step) and differ only in traced
    values (the load, the slip and ω, the soil's parameters). With several devices (GPUs, or
    CPU host devices) whose count divides the batch, the batch axis is split over them.
    Returns a list of `(final state, series)` as `run` gives them, `series["states"]` holding
    the last `keep_last` frames' states when `keep_last > 0`. Raises `ValueError` when the
    configs differ and `SPHError` naming the scene (`labels[i]`, default its index) and the
    step range when one fails; the others are lost with it (run one at a time to keep them).
    """
    scenes = list(scenes)
    if not scenes:
        return []
    cfg = scenes[0].cfg
    bad = [i for i, sc in enumerate(scenes) if sc.cfg != cfg]
    if bad:
        raise ValueError(f"scenes {bad} have another Config than scene 0 (spacing, bin, time "
                         "step or body differ): run them separately")
    labels = list(labels) if labels is not None else [str(i) for i in range(len(scenes))]
    steps_frame, n_frames = _frame_steps(cfg, duration, frames)
    states = _stack([sc.state for sc in scenes])
    soils = _stack([sc.soil for sc in scenes])
    sharding = _batch_sharding(len(scenes))
    if sharding is not None:
        states, soils = jax.device_put((states, soils), sharding)
    rows = {k: [] for k in _SERIES_KEYS}
    kept = []
    t0 = time.perf_counter()
    frame_s = steps_frame * cfg.dt
    for k in range(n_frames):
        states = _advance_batch(_frame_start(states), soils, cfg, steps_frame, checkpoint)
        _check_flags(states, k, steps_frame,
                     lambda i: f"(run {labels[i]} of a batch of {len(scenes)})")
        for key, val in zip(_SERIES_KEYS, _frame_row(states, frame_s)):
            rows[key].append(val)
        if keep_last > 0 and k >= n_frames - keep_last:
            kept.append(states)
        if progress:
            _progress(k + 1, n_frames, t0, f"{scenes[0].meta['kind']} ×{len(scenes)}")
    stacked = {key: np.asarray(jnp.stack(v)) for key, v in rows.items()}  # (frames, batch, …)
    out = []
    for i in range(len(scenes)):
        pick = functools.partial(lambda a, i: a[i], i=i)
        series = {key: jnp.asarray(v[:, i]) for key, v in stacked.items()}
        if keep_last > 0:
            series["states"] = [jax.tree_util.tree_map(pick, st) for st in kept]
        out.append((jax.tree_util.tree_map(pick, states), series))
    return out
