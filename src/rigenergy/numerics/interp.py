"""Small interpolation helpers shared by the component models (vectorised) and the compiled kernels (scalar)."""

from __future__ import annotations

import numpy as np

from rigenergy.numerics.fma import fma
from rigenergy.numerics.jit import jitable, on_register


def bilinear(x_grid: np.ndarray, y_grid: np.ndarray, z: np.ndarray, x, y) -> np.ndarray:
    """Bilinear interpolation of ``z[i, j] = f(x_grid[i], y_grid[j])``, clamped at the edges.

    ``x`` and ``y`` broadcast against each other; the result has their broadcast shape. A NaN in
    ``x`` or ``y`` gives NaN there (as ``np.interp`` does), not an index error.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    nx, ny = len(x_grid), len(y_grid)
    fx = np.interp(x, x_grid, np.arange(nx, dtype=float))
    fy = np.interp(y, y_grid, np.arange(ny, dtype=float))
    nan = None
    if np.isnan(fx).any() or np.isnan(fy).any():
        nan = np.isnan(fx) | np.isnan(fy)
        fx, fy = np.nan_to_num(fx), np.nan_to_num(fy)
    ix = np.minimum(fx.astype(np.int64), nx - 2)   # fx, fy >= 0: truncation is the floor
    iy = np.minimum(fy.astype(np.int64), ny - 2)
    tx = fx - ix
    ty = fy - iy
    zf = np.ascontiguousarray(z, dtype=float).ravel()
    i00 = ix * ny + iy
    z00 = zf[i00]
    z01 = zf[i00 + 1]
    z10 = zf[i00 + ny]
    z11 = zf[i00 + ny + 1]
    out = (1 - tx) * ((1 - ty) * z00 + ty * z01) + tx * ((1 - ty) * z10 + ty * z11)
    return out if nan is None else np.where(nan, np.nan, out)


@jitable
def knots_at_or_below(x, xp):
    """How many knots of the increasing ``xp`` are <= ``x`` (bisection; 0 for NaN): the segment of
    ``x`` for :func:`interp_scalar` and :func:`interp_segments`."""
    lo = 0
    hi = xp.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if x >= xp[mid]:
            lo = mid + 1
        else:
            hi = mid
    return lo


@jitable
def interp_scalar(x, xp, fp):
    """``np.interp(x, xp, fp)`` for one float ``x`` inside compiled kernels, bit for bit.

    numba's ``np.interp`` boxes a scalar into arrays (two heap allocations per call); this is the
    same arithmetic (numba's facsimile of numpy's ``arr_interp``: clamping, the exact-knot case,
    the slope, and the NaN fallback) without them. ``xp`` increasing, as for ``np.interp``.
    """
    n = xp.shape[0]
    if np.isnan(x):
        return x
    if n == 1:
        return fp[0] * 1.0
    if x > xp[n - 1]:
        return fp[n - 1] * 1.0
    if x < xp[0]:
        return fp[0] * 1.0
    j = knots_at_or_below(x, xp) - 1  # the largest j with xp[j] <= x (what numpy's search with a guess returns)
    if j == n - 1 or xp[j] == x:
        return fp[j] * 1.0
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    res = slope * (x - xp[j]) + fp[j]
    if np.isnan(res):
        res = slope * (x - xp[j + 1]) + fp[j + 1]
        if np.isnan(res) and fp[j] == fp[j + 1]:
            res = fp[j] * 1.0
    return res


def segment_table(xp, fp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.interp(x, xp, fp)`` as straight lines: (knots ``xp``, intercepts ``a``, slopes ``b``) with
    ``np.interp(x, xp, fp) = a[j] + b[j] x`` on segment ``j`` = the number of knots <= x, which
    :func:`interp_segments` evaluates. Segments 0 and ``len(xp)`` are the constant ends (np.interp's
    clamping); ``xp`` increasing, at least two knots."""
    xp = np.asarray(xp, dtype=float)
    fp = np.asarray(fp, dtype=float)
    slope = np.diff(fp) / np.diff(xp)
    b = np.concatenate(([0.0], slope, [0.0]))
    a = np.concatenate(([fp[0]], fp[:-1] - slope * xp[:-1], [fp[-1]]))
    return np.ascontiguousarray(xp), a, b


@jitable
def interp_segments(x, knots, a, b, scale):
    """``scale * np.interp(x, xp, fp)`` for one float ``x`` from :func:`segment_table`'s lines, as
    one fused multiply-add on ``x`` (:func:`rigenergy.numerics.fma.fma`): the shortest path from
    ``x`` to the value, for a serial recursion through the table (the compiled quasi-static
    engine's SOC). Equal to :func:`interp_scalar` to within rounding (not bit for bit: the
    intercept form rounds differently); NaN gives NaN."""
    j = knots_at_or_below(x, knots)  # 0 below the table (and for NaN), len(knots) at or above its end
    return fma(scale * b[j], x, scale * a[j])


def interp(x, xp, fp):
    """``np.interp(x, xp, fp)`` in component functions that the compiled kernels share: inside a
    kernel, a float ``x`` goes to :func:`interp_scalar` (the same bits without numba's two heap
    allocations per call); arrays, and all uncompiled use, to ``np.interp`` itself."""
    return np.interp(x, xp, fp)


@on_register
def _install_interp_overload() -> None:
    from numba import types
    from numba.extending import overload

    @overload(interp, inline="always")
    def _interp_overload(x, xp, fp):
        if isinstance(x, types.Float):
            def scalar(x, xp, fp):
                return interp_scalar(x, xp, fp)
            return scalar

        def array(x, xp, fp):
            return np.interp(x, xp, fp)
        return array
