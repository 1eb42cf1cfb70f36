"""Many shifts of one machine that differ only in their chargers' ratings, simulated together.

The pack x charger sizing simulates every pack with every candidate charger rating. For one pack
the shifts of the ratings have the same periods but for the connected periods' ``charger_limit_W``
(:meth:`~rigenergy.study.shift.description.Shift.with_charger_limit`), so :func:`simulate_shifts`
steps each drill, charge or idle period once for all of them (the step functions work on arrays of
states; the rating is an array of the batch) and runs a tram leg once per distinct start state.
Every shift gets the numbers it gets alone from :func:`~rigenergy.study.shift.simulate.simulate_shift`:
the step's operations are elementwise, and the pack resistance is taken per state
(:func:`~rigenergy.study.shift.simulate.per_state_resistance_ohm`). Where a stepped period raises
(some shift breaks a limit in it), that period is redone shift by shift, so that each one ends
with its own outcome and error message; the shifts that failed leave the batch.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from rigenergy.errors import ShiftInfeasibleError
from rigenergy.study.shift import machine as mach
from rigenergy.study.shift.description import Period, Shift
from rigenergy.study.shift.simulate import (ShiftResult, State, _add_period, _result, _stepped_part, _tram_part,
                                            per_state_resistance_ohm, simulate_shift, stepped_period, tram)


def _batchable(shifts: Sequence[Shift]) -> bool:
    """True when the shifts differ at most in the connected periods' charger ratings."""
    first = shifts[0]
    for s in shifts[1:]:
        if (len(s.periods) != len(first.periods)
                or dataclasses.replace(s, periods=()) != dataclasses.replace(first, periods=())):
            return False
        for p, q in zip(s.periods, first.periods):
            if p is not q and (not p.connected or dataclasses.replace(p, charger_limit_W=0.0)
                               != dataclasses.replace(q, charger_limit_W=0.0)):
                return False
    return True


def simulate_shifts(m: mach.Machine, shifts: Sequence[Shift]) -> list:
    """``simulate_shift(m, s)`` (strict, full charging power) of every shift in ``shifts``: a
    :class:`~rigenergy.study.shift.simulate.ShiftResult` or the
    :class:`~rigenergy.errors.ShiftInfeasibleError` it raises, per shift (see the module text)."""
    if len(shifts) < 2 or not _batchable(shifts):
        out = []
        for s in shifts:
            try:
                out.append(simulate_shift(m, s))
            except ShiftInfeasibleError as exc:
                out.append(exc)
        return out
    n = len(shifts)
    out: list = [None] * n
    states = [State(s.initial_soc_pct, s.initial_battery_C, s.initial_motor_C) for s in shifts]
    parts: list = [[] for _ in range(n)]
    periods: list = [[] for _ in range(n)]
    alive = list(range(n))
    t = 0.0
    for i, p in enumerate(shifts[0].periods):
        if not alive:
            break
        if p.kind == "tram":
            done = _tram_batch(m, p, [states[j] for j in alive], t)
        else:
            done = _stepped_batch(m, [shifts[j].periods[i] for j in alive], [states[j] for j in alive], t)
        for j, part in zip(list(alive), done):
            if isinstance(part, ShiftInfeasibleError):
                out[j] = part
                alive.remove(j)
                continue
            _add_period(parts[j], periods[j], i, shifts[j].periods[i], states[j], part)
            states[j] = part[1]
        t += p.duration_s
    for j in alive:
        out[j] = _result(m, shifts[j], parts[j], periods[j], states[j])
    return out


def _tram_batch(m: mach.Machine, p: Period, states: list, t0_s: float) -> list:
    """The tram leg from every state (once per distinct state): parts or errors."""
    seen: dict = {}
    out = []
    for s in states:
        key = (float(s.soc_pct), float(s.battery_C), float(s.motor_C))
        if key not in seen:
            try:
                rows, end = tram(m, p, s, t0_s, True)
                seen[key] = _tram_part(m, rows, end)
            except ShiftInfeasibleError as exc:
                seen[key] = exc
        out.append(seen[key])
    return out


def _stepped_batch(m: mach.Machine, ps: list, states: list, t0_s: float) -> list:
    """A stepped period for every (period, state) at once; redone one by one where it raises."""
    p = ps[0]
    if len(ps) > 1:
        if p.connected:
            p = dataclasses.replace(p, charger_limit_W=np.array([q.charger_limit_W for q in ps], dtype=float))
        batch = State(*(np.array([getattr(s, k) for s in states], dtype=float)
                        for k in ("soc_pct", "battery_C", "motor_C")))
        try:
            rows, end, checks = stepped_period(m, p, batch, t0_s, np.inf, True, per_state_resistance_ohm)
        except ShiftInfeasibleError:
            pass
        else:
            return [_column(rows, end, checks, j) for j in range(len(ps))]
    out = []
    for q, s in zip(ps, states):
        try:
            out.append(_stepped_part(*stepped_period(m, q, s, t0_s, np.inf, True)))
        except ShiftInfeasibleError as exc:
            out.append(exc)
    return out


def _column(rows: dict, end: State, checks: dict, j: int) -> tuple:
    """The part of state ``j`` of a batched stepped period (as :func:`_stepped_part` of it alone)."""
    cols = {}
    for k, v in rows.items():
        a = np.asarray(v, dtype=float)
        cols[k] = a if a.ndim == 1 else a[:, j].copy()
    return _stepped_part(cols, State(end.soc_pct[j], end.battery_C[j], end.motor_C[j]),
                         {k: checks[k][j] for k in ("peak_battery_C", "cycle_virtual", "calendar_virtual")})


__all__ = ["simulate_shifts", "ShiftResult"]
