"""Evaluating a function over a large batch: vmapped, in chunks (for progress and memory), and
sharded across devices with JAX's own ``jax.shard_map`` when more than one is available.

Each device runs its own vmapped computation (its own Newton and solver loops), so no device
waits on another's iterations (JAX_NOTES sec. 6: ``shard_map`` with ``vmap`` inside rather than a
``NamedSharding`` over a vmapped loop). On CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=N``
set before JAX starts splits the cores into N devices.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

__all__ = ["map_batched", "ProgressPrinter"]


def _leading(tree) -> int:
    sizes = {leaf.shape[0] for leaf in jax.tree_util.tree_leaves(tree) if hasattr(leaf, "shape") and leaf.ndim > 0}
    if len(sizes) != 1:
        raise ValueError(f"batched leaves must share one leading axis, got sizes {sorted(sizes)}")
    return sizes.pop()


def _pad(tree, n_to):
    def pad(leaf):
        n = leaf.shape[0]
        if n == n_to:
            return leaf
        return jnp.concatenate([leaf, jnp.repeat(leaf[-1:], n_to - n, axis=0)])

    return jax.tree_util.tree_map(pad, tree)


@eqx.filter_jit
def _run(fn, batch, n_devices: int):
    """vmap of ``fn`` over ``batch``; across ``n_devices`` devices with shard_map when > 1.
    ``fn``'s arrays are passed in replicated, so a new value of them does not recompile."""
    dyn, static = eqx.partition(fn, eqx.is_array)
    body = lambda d, b: jax.vmap(eqx.combine(d, static))(b)
    if n_devices > 1:
        mesh = Mesh(np.array(jax.devices()[:n_devices]), ("batch",))
        body = jax.shard_map(body, mesh=mesh, in_specs=(PartitionSpec(), PartitionSpec("batch")),
                             out_specs=PartitionSpec("batch"), check_vma=False)
    return body(dyn, batch)


def map_batched(fn: Callable, batch, *, shard: bool | None = None, chunk_size: int | None = None,
                progress: Callable[[int, int], None] | None = None):
    """``jax.vmap(fn)(batch)``, computed in chunks and across devices.

    Args:
        fn: a pure function of one batch element (a pytree slice) returning a pytree; make it
            an ``equinox.Module`` (arrays as fields, configuration static) so that repeated
            calls with new values reuse one compilation.
        batch: pytree whose leaves share a leading batch axis.
        shard: split each chunk across all of ``jax.devices()`` (default: when there is more
            than one device).
        chunk_size: elements per call (default: the whole batch); every chunk has the same
            shape, so there is one compilation.
        progress: called with (done, total) after each chunk.
    """
    n = _leading(batch)
    k = jax.device_count() if (shard is None or shard) else 1
    chunk = n if chunk_size is None else max(1, min(chunk_size, n))
    chunk = -(-chunk // k) * k  # a multiple of the device count
    outs = []
    for start in range(0, n, chunk):
        piece = jax.tree_util.tree_map(lambda leaf: leaf[start : start + chunk], batch)
        m = _leading(piece)
        out = _run(fn, _pad(piece, chunk), k)
        outs.append(jax.tree_util.tree_map(lambda leaf: leaf[:m], out))
        if progress is not None:
            jax.block_until_ready(outs[-1])
            progress(min(start + chunk, n), n)
    if len(outs) == 1:
        return outs[0]
    return jax.tree_util.tree_map(lambda *leaves: jnp.concatenate(leaves), *outs)


class ProgressPrinter:
    """A one-line progress bar on a stream (stderr by default) for :func:`map_batched`."""

    def __init__(self, label: str, stream=None, width: int = 30):
        import sys

        self.label, self.stream, self.width = label, stream or sys.stderr, width

    def __call__(self, done: int, total: int) -> None:
        filled = int(self.width * done / total)
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {done}/{total}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
