"""Fused multiply-add, ``fma(a, b, c) = a * b + c``, for component functions the compiled kernels share.

In plain numpy code (the numpy engines, and every call outside a kernel) it is what it says: a
product and a sum, each rounded. Inside a compiled kernel (registered with numba on
:func:`rigenergy.numerics.jit.register`, like :func:`rigenergy.numerics.interp.interp`) a call on
floats is LLVM's ``llvm.fma.f64``: the product and the sum rounded once, one instruction where the
CPU has FMA (x86-64 since 2013, every ARMv8) and a correctly rounded software fused multiply-add
where it has not. The compiled results therefore differ from the numpy ones by rounding only, and
are the same on every machine with or without the instruction.

Why: on a serial dependency chain (the compiled quasi-static engine's SOC recursion, one step per
sample) every multiply-add costs the latency of two instructions without it and of one with it.
"""

from __future__ import annotations

from rigenergy.numerics.jit import on_register


def fma(a, b, c):
    """``a * b + c`` (fused, rounded once, inside compiled kernels; see the module)."""
    return a * b + c


@on_register
def _install_fma_overload() -> None:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic, overload

    @intrinsic
    def _fused(typingctx, a, b, c):
        def codegen(context, builder, sig, args):
            d = ir.DoubleType()
            fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
            return builder.call(fn, args)
        return types.float64(types.float64, types.float64, types.float64), codegen

    @overload(fma, inline="always")
    def _fma_overload(a, b, c):
        if all(isinstance(x, types.Float) for x in (a, b, c)):
            def fused(a, b, c):
                return _fused(float(a), float(b), float(c))
            return fused

        def plain(a, b, c):
            return a * b + c
        return plain


__all__ = ["fma"]
