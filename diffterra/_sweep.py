"""Grid sweeps: loads × slips × parameter sets in one jitted call, sharded over local devices."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._checks import check_inputs
from ._quadrature import DEFAULT_QUADRATURE, Quadrature
from ._sinkage import Solution, _solve_jit


def _n_sets(tree):
    sizes = {np.shape(x)[0] for x in jax.tree.leaves(tree) if np.ndim(x) > 0}
    for x in jax.tree.leaves(tree):
        if np.ndim(x) > 1:
            raise ValueError("sweep: parameter leaves must be scalars or 1-D arrays of one "
                             f"length (one entry per parameter set), got shape {np.shape(x)}")
    if len(sizes) > 1:
        raise ValueError(f"sweep: parameter sets of different lengths {sorted(sizes)}")
    return sizes.pop() if sizes else None


def sweep(wheel, soil, angles, loads, slips, *, devices=None,
          quadrature: Quadrature = DEFAULT_QUADRATURE, rtol: float | None = None,
          max_steps: int = 60) -> Solution:
    """Solve every combination of parameter set × load × slip in one jitted, sharded call.

    **Arguments:**

    - `wheel`, `soil`, `angles`: parameter pytrees whose leaves are scalars or 1-D arrays of a
      common length P (P parameter sets, e.g. a batch of soils).
    - `loads` [N] and `slips` [-]: 1-D grids of length L and S.
    - `devices`: devices to shard the flattened batch over (default: all local devices, e.g.
      every GPU; on CPU, `XLA_FLAGS=--xla_force_host_platform_device_count=N` makes N).

    **Returns:** a `Solution` whose fields have shape (P, L, S), or (L, S) without sets.
    Entries over capacity come back with `converged=False` (no exception).
    """
    loads = np.atleast_1d(np.asarray(loads, dtype=float))
    slips = np.atleast_1d(np.asarray(slips, dtype=float))
    if loads.ndim != 1 or slips.ndim != 1:
        raise ValueError("sweep: loads and slips must be 1-D grids")
    params = (wheel, soil, angles)
    n_sets = _n_sets(params)
    check_inputs(wheel, soil, angles, slip=slips[:, None], load=loads)
    p = 1 if n_sets is None else n_sets
    grid = (p, loads.size, slips.size)
    dtype = jnp.result_type(*jax.tree.leaves(params), loads.dtype)

    def expand(x):
        x = jnp.asarray(x, dtype)
        x = x.reshape((-1, 1, 1)) if x.ndim == 1 else x
        return jnp.broadcast_to(x, grid).reshape(-1)

    flat_params = jax.tree.map(expand, params)
    flat_load = jnp.broadcast_to(jnp.asarray(loads, dtype)[None, :, None], grid).reshape(-1)
    flat_slip = jnp.broadcast_to(jnp.asarray(slips, dtype)[None, None, :], grid).reshape(-1)
    devices = list(jax.local_devices() if devices is None else devices)
    total = flat_load.size
    pad = -total % len(devices)

    def shard(x):
        x = jnp.pad(x, (0, pad), mode="edge")
        mesh = Mesh(np.array(devices), ("batch",))
        return jax.device_put(x, NamedSharding(mesh, PartitionSpec("batch")))

    args = jax.tree.map(shard, (*flat_params, flat_load, flat_slip))
    sol = _solve_jit(*args, quadrature, rtol, max_steps)
    out_shape = grid if n_sets is not None else grid[1:]
    return jax.tree.map(lambda x: x[:total].reshape(out_shape), sol)
