"""`materialize`: make XLA compute a value once into memory instead of inside each consumer.

Why it exists: XLA on CPU fuses every elementwise producer into each of its consumers and
recomputes it there, and it drops `optimization_barrier`. A value read by many outputs (the
Threefry draws, an RK stage's sines/cosines and right-hand side, the `done` flag every state
leaf selects on) is then recomputed per output: measured 3-10x slower (benchmarks/README.md,
"Library changes made for speed"). The operands and results of a conditional, though, live
in memory. `materialize` routes its values through a `lax.cond` whose both branches return
them exactly, so the numbers never change, only where they are stored.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _identity_conditional(values: tuple) -> tuple:
    # Both branches return `values` exactly (x * 1 is an identity, also for NaN and -0.0), so
    # the predicate, a runtime value XLA cannot fold, never changes the result.
    # x == x is False only for NaN, so XLA may not fold it for a float (it does for integers).
    first = jnp.ravel(values[0])[0].astype(jnp.float32)
    return jax.lax.cond(first == first, lambda v: v, lambda v: tuple(x * jnp.ones((), x.dtype) for x in v), values)


@jax.custom_batching.custom_vmap
def _materialize_batched(values: tuple) -> tuple:
    return _identity_conditional(values)


@_materialize_batched.def_vmap
def _materialize_vmap_rule(axis_size, in_batched, values):
    # Stay a conditional on the whole batch (vmap would turn it into a fusible select).
    # in_batched mirrors the arguments: one tuple of flags, one per value.
    (values_batched,) = in_batched
    values = tuple(x if batched else jnp.broadcast_to(x, (axis_size, *jnp.shape(x)))
                   for x, batched in zip(values, values_batched, strict=True))
    return _materialize_batched(values), tuple(True for _ in values)


@jax.custom_jvp
def materialize(values: tuple) -> tuple:
    """`values` (a tuple of arrays) unchanged, but computed once into memory (also under `vmap`).

    Use it on a value many outputs read whose recomputation costs more than a store.
    """
    return _materialize_batched(tuple(values))


@materialize.defjvp
def _materialize_jvp(primals, tangents):
    return materialize(*primals), tuple(tangents[0])
