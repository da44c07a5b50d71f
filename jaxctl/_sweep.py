"""``sweep``: run a function over a batch of parameters or scenarios, chunked and sharded."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._internal.progress import Progress

__all__ = ["grid", "sweep"]


@functools.lru_cache(maxsize=64)
def _compiled(fn: Callable, devices: tuple) -> tuple[Callable, NamedSharding]:
    """One jitted ``vmap(fn)`` per (function, devices): repeated sweeps reuse the compiled program."""
    mesh = Mesh(np.array(devices), ("batch",))
    sharding = NamedSharding(mesh, PartitionSpec("batch"))
    return jax.jit(jax.vmap(fn), in_shardings=sharding, out_shardings=sharding), sharding


def _batch_size(batch: Any) -> int:
    leaves = jax.tree.leaves(batch)
    if not leaves:
        raise ValueError("batch has no array leaves")
    sizes = {np.shape(leaf)[0] if np.ndim(leaf) else None for leaf in leaves}
    if None in sizes or len(sizes) != 1:
        raise ValueError(f"every leaf of batch needs the same leading (batch) axis, got sizes {sizes}")
    return sizes.pop()


def _to_global(chunk: Any, sharding: NamedSharding) -> Any:
    """Place a host-resident chunk on the mesh (works unchanged on one or many hosts)."""

    def put(leaf):
        if isinstance(leaf, jax.Array) and jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            return jax.device_put(leaf, sharding)
        leaf = np.asarray(leaf)
        return jax.make_array_from_callback(leaf.shape, sharding, lambda index: leaf[index])

    return jax.tree.map(put, chunk)


def _to_host(out: Any) -> Any:
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(out, tiled=True)
    return jax.tree.map(np.asarray, out)


def sweep(
    fn: Callable[[Any], Any],
    batch: Any,
    *,
    chunk_size: int | None = None,
    devices: Sequence[jax.Device] | None = None,
    progress: bool = True,
    label: str = "sweep",
) -> Any:
    """Evaluate ``fn`` on every member of ``batch``: ``jit(vmap(fn))`` chunked and sharded.

    ``batch`` is a pytree whose leaves share a leading batch axis ``B`` (arrays or PRNG key arrays);
    ``fn`` maps one member (the same pytree without that axis) to a pytree of arrays. The batch is cut
    into chunks of ``chunk_size`` members (bounding memory; the last chunk is padded so every chunk has
    one compiled shape), each chunk is sharded along the batch axis over ``devices`` with
    ``jax.sharding`` (on several hosts after ``jax.distributed.initialize()`` the same code shards over
    all of them), and chunk ``i + 1`` is dispatched before chunk ``i`` is fetched.

    Args:
        fn: a pure function of one batch member; keep the same function object between calls to reuse
            the compiled program.
        batch: pytree with leading axis ``B`` on every leaf (see :func:`grid`).
        chunk_size: members per chunk (rounded up to a multiple of the device count); default all. On
            CPU a few hundred members per chunk keeps long scans in cache: for the 4-state closed loop of
            ``benchmarks/simulate.py`` chunks of 500 ran about 2.5x faster than one chunk of 10,000.
        devices: devices to shard over (default ``jax.devices()``).
        progress: print a progress bar on stderr.
        label: text in front of the progress bar.

    Returns:
        The stacked results, a pytree of NumPy arrays with leading axis ``B`` (host memory: sweep is a
        driver for large batches; inside a differentiated function use ``jax.vmap`` directly).

    Example:
        >>> import jax.numpy as jnp, jaxctl
        >>> out = jaxctl.sweep(lambda p: p["a"] * p["b"], jaxctl.grid(a=[1.0, 2.0], b=[3.0, 4.0]),
        ...                    progress=False)
        >>> out.tolist()
        [3.0, 4.0, 6.0, 8.0]
    """
    size = _batch_size(batch)
    devices = tuple(jax.devices() if devices is None else devices)
    n_dev = len(devices)
    chunk = size if chunk_size is None else int(chunk_size)
    if chunk < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    chunk = -(-min(chunk, size) // n_dev) * n_dev
    run, sharding = _compiled(fn, devices)

    def piece(start: int) -> Any:
        idx = np.minimum(np.arange(start, start + chunk), size - 1)  # pad with the last member
        return _to_global(jax.tree.map(lambda leaf: leaf[idx], batch), sharding)

    starts = list(range(0, size, chunk))
    results = []
    with Progress(size, label, enabled=progress) as bar:
        pending = run(piece(starts[0]))
        for i, start in enumerate(starts):
            following = run(piece(starts[i + 1])) if i + 1 < len(starts) else None
            n = min(chunk, size - start)
            results.append(jax.tree.map(lambda a, n=n: a[:n], _to_host(pending)))
            bar.update(n)
            pending = following
    return jax.tree.map(lambda *parts: np.concatenate(parts, axis=0), *results)


def grid(**axes: Any) -> dict[str, Any]:
    """Cartesian product of named parameter axes, flattened to one batch axis.

    Each value is a sequence or array whose leading axis enumerates that parameter's values (arrays
    with trailing dimensions and PRNG key arrays are fine). The result maps each name to an array of
    length ``prod(len(v))``, the first axis varying slowest (``'ij'`` order), so a result of
    :func:`sweep` reshapes to ``(len(axes[0]), len(axes[1]), ...)``.

    Example:
        >>> g = grid(gamma=[1.0, 5.0, 20.0], sigma=[1e4, 1e8])
        >>> g["gamma"].tolist(), g["sigma"].tolist()
        ([1.0, 1.0, 5.0, 5.0, 20.0, 20.0], [10000.0, 100000000.0, 10000.0, 100000000.0, 10000.0, 100000000.0])
    """
    if not axes:
        raise ValueError("grid needs at least one named axis")
    values = {}
    for name, v in axes.items():
        if not (isinstance(v, jax.Array) and jnp.issubdtype(v.dtype, jax.dtypes.prng_key)):
            v = np.asarray(v)
        if v.ndim == 0 or v.shape[0] == 0:
            raise ValueError(f"axis {name!r} needs a non-empty leading axis, got shape {v.shape}")
        values[name] = v
    index = np.array(list(itertools.product(*(range(v.shape[0]) for v in values.values()))))
    return {name: v[index[:, i]] for i, (name, v) in enumerate(values.items())}
