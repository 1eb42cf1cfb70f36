"""The driver of the compiled quasi-static engine (:func:`rigenergy.simulation.qss.simulate_qss`
with ``engine="compiled"``): the kernel's inputs (:mod:`rigenergy.simulation.qss_pack`), its
output arrays, and the choice between a batch (rows in parallel), a single run shared with the
helper thread (:mod:`rigenergy.numerics.worker`) and the serial single run
(:mod:`rigenergy.simulation.qss_kernel`). Imports numba through the kernel: imported only when
the compiled engine is asked for.
"""

from __future__ import annotations

import numba
import numpy as np

from rigenergy.numerics import worker
from rigenergy.simulation import qss_kernel as kernel
from rigenergy.simulation.qss_pack import _S, SERIES, _parameters, memo

WAIT_LIMIT, BACKOFF_RUNS = 200_000, 50  # the caller's checks waiting (about 1 ms), and the serial runs then
#: runs: serial runs left; count: back-offs so far; health[0]: helpers that left a full ring (the caller
#: was slower for a while; not a back-off: the helper then only stops early). The benchmark prints both.
_backoff = {"runs": 0, "count": 0, "health": np.zeros(1, dtype=np.int64)}


def _shared(n_chunks: int) -> bool:
    """Whether a run of ``n_chunks`` chunks is shared: not one chunk, nor for BACKOFF_RUNS runs after
    the caller waited WAIT_LIMIT checks for the helper's chunk (the helper's thread was descheduled:
    the other core is busy, and two threads then cost more than one)."""
    if _backoff["runs"] > 0:
        _backoff["runs"] -= 1
        return False
    return n_chunks > 1 and worker.available() and not numba.config.DISABLE_JIT


_state = {"loaded": False}


def _loaded() -> bool:
    """Both functions of a shared run are loaded in this process. Before, the first call loads them
    (from the numba cache, or compiles them), so the first shared run is the caller's alone and the
    helper only loads its part (a helper started with it would fill the ring for nothing). Once
    true it stays so (asking numba costs about 15 us a run)."""
    if not _state["loaded"]:
        _state["loaded"] = all(getattr(f, "signatures", True) for f in (kernel.run_row_shared, kernel.claim_chunks))
    return _state["loaded"]


def _plan(stage_names, names) -> tuple:
    """(slot: the row of the output array that each kernel series goes to, -1 if not kept;
    [(name, its row, or -1 if the kernel does not write it)] in ``names`` order) for a run
    returning ``names`` (stage losses under their stage names). Made once per vehicle and names."""
    stage_key = {f"loss_{s}_W": f"loss_stage{i + 1}_W" for i, s in enumerate(stage_names)}
    wanted = [stage_key.get(k, k) for k in names]
    kernel_names = [k for k in wanted if k in _S]
    slot = np.full(len(SERIES), -1, dtype=np.int64)
    for j, k in enumerate(kernel_names):
        slot[_S[k]] = j
    rows = [(k, kernel_names.index(w) if w in _S else -1) for k, w in zip(names, wanted)]
    return slot, len(kernel_names), rows


def run(vehicle, cycle_arrays, cycle_name, n_batch, names, forward: bool, temperature_C, soc0_pct):
    """Run the kernel for ``n_batch`` rows (None: unbatched) over ``cycle_arrays`` (the intervals'
    mean speed, acceleration, grade and length): a batch's rows in parallel, a single run shared
    with the helper thread when one is available (:func:`rigenergy.numerics.worker.available`),
    else serial; returns ({name: array} for the kernel's series
    among ``names`` -- stage losses under their stage names --, extras)."""
    from rigenergy.errors import BatteryLimitError

    n = 1 if n_batch is None else n_batch
    if np.ndim(soc0_pct) == 0:
        key = ("parameters", n, float(temperature_C), float(soc0_pct))
        P, shares, bt, has_bms_soc, tc, mt, extra = memo(vehicle, key, lambda: _parameters(vehicle, n, temperature_C,
                                                                                          soc0_pct))
    else:
        P, shares, bt, has_bms_soc, tc, mt, extra = _parameters(vehicle, n, temperature_C, soc0_pct)
    slot, n_out, rows = memo(vehicle, ("plan", tuple(names)), lambda: _plan(extra["stage_names"], names))
    v_c, a_c, g_c, dt = (np.ascontiguousarray(x, dtype=float) for x in cycle_arrays)
    out = np.empty((n_out, n, len(v_c)))
    status = np.zeros((n, 7))
    size = max(1, min(kernel.CHUNK, len(v_c)))
    n_chunks = -(-len(v_c) // size)
    if n == 1 and _shared(n_chunks):
        width = min(kernel.RING, n_chunks) * size
        sa, cy = np.empty((kernel.N_FIELDS, len(shares), width)), np.empty((4, width))
        ctl = np.zeros(kernel.CTL_DONE + n_chunks, dtype=np.int64)
        args = (P[0], shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, forward, ctl, size, 0, _backoff["health"])
        try:
            if _loaded():
                worker.submit(kernel.claim_chunks, args)
            else:  # the first run in this process: the caller alone, the helper only loads its code
                worker.submit(kernel.claim_chunks, args[:12] + (np.full_like(ctl, n_chunks),) + args[13:])
            kernel.run_row_shared(P[0], shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, sa, cy,
                                  status[0], ctl, size, 0)
        finally:  # also on an error or an interrupt: the helper stops claiming
            kernel.close_shared(ctl)
        if status[0, 6] > WAIT_LIMIT:
            _backoff.update(runs=BACKOFF_RUNS, count=_backoff["count"] + 1)
    elif n == 1:
        kernel.run_row(0, P[0], shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out,
                np.empty((kernel.N_FIELDS, len(shares), size)), np.empty((4, size)), status[0])
    else:
        kernel.run_batch(P, shares, v_c, a_c, g_c, dt, bt, has_bms_soc, tc, mt, slot, forward, out, status, kernel.CHUNK)
    bad = np.flatnonzero(status[:, 0])
    if bad.size:
        k, p_W, p_max = status[bad[0], :3]
        raise BatteryLimitError(
            f"battery cannot deliver {p_W / 1e3:.1f} kW in cycle '{cycle_name}' (interval {int(k) - 1}): the "
            f"OCV-R limit OCV^2/(4R) is {p_max / 1e3:.1f} kW; use a larger pack or less power")
    series = {}
    for k, j in rows:
        if j >= 0:
            series[k] = out[j, 0] if n_batch is None else out[j]
    return series, extra
