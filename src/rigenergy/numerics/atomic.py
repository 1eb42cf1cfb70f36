"""Atomic operations on int64 array elements for compiled kernels that share work between two
threads (numba has none of its own): LLVM's ``atomicrmw add``, ``cmpxchg``, ``load atomic
acquire`` and ``store atomic release`` on ``a[i]``.

The protocol they serve (:mod:`rigenergy.simulation.qss_kernel`): a counter that threads
``fetch_add`` (or ``compare_exchange``, to claim only a given piece) to claim the next piece of
work, and one flag per piece that its claimer sets with ``store_release`` after writing the
piece's results, which the consumer reads with ``load_acquire`` before reading those results. Imports numba: only kernel modules import it.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _pointer(context, builder, sig, args):
    ary_type = sig.args[0]
    ary = context.make_array(ary_type)(context, builder, args[0])
    return cgutils.get_item_pointer(context, builder, ary_type, ary, [args[1]])


def _check(a, i):
    if not (isinstance(a, types.Array) and a.dtype == types.int64 and a.ndim == 1 and isinstance(i, types.Integer)):
        raise TypeError(f"expected a 1-d int64 array and an integer index, got {a} and {i}")


@intrinsic
def fetch_add(typingctx, a, i, value):
    """``old = a[i]; a[i] += value; return old`` as one atomic step (sequentially consistent)."""
    _check(a, i)

    def codegen(context, builder, sig, args):
        return builder.atomic_rmw("add", _pointer(context, builder, sig, args), args[2], "seq_cst")
    return types.int64(a, i, types.int64), codegen


@intrinsic
def compare_exchange(typingctx, a, i, expected, value):
    """``a[i] = value`` if ``a[i] == expected``, as one atomic step; returns whether it was done."""
    _check(a, i)

    def codegen(context, builder, sig, args):
        pair = builder.cmpxchg(_pointer(context, builder, sig, args), args[2], args[3], "seq_cst", "seq_cst")
        return builder.extract_value(pair, 1)
    return types.boolean(a, i, types.int64, types.int64), codegen


@intrinsic
def load_acquire(typingctx, a, i):
    """``a[i]``, read atomically; the writes its setter made before its release are visible after."""
    _check(a, i)

    def codegen(context, builder, sig, args):
        return builder.load_atomic(_pointer(context, builder, sig, args), "acquire", 8)
    return types.int64(a, i), codegen


@intrinsic
def store_release(typingctx, a, i, value):
    """``a[i] = value``, written atomically after every write before it."""
    _check(a, i)

    def codegen(context, builder, sig, args):
        builder.store_atomic(args[2], _pointer(context, builder, sig, args), "release", 8)
        return context.get_dummy_value()
    return types.void(a, i, types.int64), codegen


__all__ = ["compare_exchange", "fetch_add", "load_acquire", "store_release"]
