"""The compiled QSS engine's single run on two cores (qss_kernel.run_row_shared + claim_chunks on
the helper thread of numerics.worker) gives the serial kernel's series bit for bit, however the
chunks fall between the threads; and the atomic operations it rests on are atomic.

The serial kernel (qss_kernel.run_row, RIGENERGY_THREADS=1) is the reference: it is checked
against the numpy engine in test_qss_engines.py. Chunks of 64 intervals here, so that a run has
many chunks and both threads claim some.
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from rigenergy.errors import BatteryLimitError
from rigenergy.numerics import atomic, worker
from rigenergy.parameters.vehicle import with_values
from rigenergy.simulation import qss_kernel as qk
from rigenergy.simulation import qss_pack
from rigenergy.simulation.cycle import Cycle
from rigenergy.simulation.qss import simulate_qss


def _descent(seconds=150.0, grade=-0.14):
    t = np.arange(int(seconds * 10) + 1) / 10.0
    v = np.minimum(10.0 / 3.6, np.minimum(0.4 * t, 0.4 * (t[-1] - t)))
    return Cycle("descent", t, v, np.full_like(t, grade))


def _serial(monkeypatch, vehicle, cycle, **kw):
    with monkeypatch.context() as m:
        m.setenv("RIGENERGY_THREADS", "1")
        assert not worker.available()
        return simulate_qss(vehicle, cycle, engine="compiled", **kw)


def _assert_identical(a, b):
    assert list(a.series) == list(b.series)
    for k in a.series:
        assert np.array_equal(np.asarray(a.series[k]), np.asarray(b.series[k])), k


CASES = {
    "duty": lambda v: (v["boomer"], "boomer_ramp.yaml", {}),
    "bms_cold": lambda v: (v["test_vehicle"], "slope_route.yaml", dict(battery_temperature_C=-2.0)),
    # regeneration cut above regen_soc_max_pct: the SOC pass changes torques, so the speculative
    # forward accounting of those chunks is redone
    "regen_cut": lambda v: (v["boomer"], None, dict(soc0_pct=v["boomer"].controller.regen_soc_max_pct + 0.5)),
    # the pack's charge limit binds: bisection of the regen torque in the SOC pass
    "charge_limit": lambda v: (with_values(v["boomer"], {"battery.cell.max_charge_current_A": 5.0}), None, {}),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("chunk", [64, 2048])
def test_shared_run_equals_the_serial_kernel(monkeypatch, vehicles, cycles, case, chunk):
    vehicle, cname, kw = CASES[case](vehicles)
    cycle = cycles[cname] if cname else _descent()
    monkeypatch.setattr(qk, "CHUNK", chunk)
    a = _serial(monkeypatch, vehicle, cycle, **kw)
    monkeypatch.setattr(worker, "available", lambda: True)  # the shared run, also on a one-CPU machine
    for _ in range(3):  # the split between the threads differs from run to run; the numbers may not
        _assert_identical(a, simulate_qss(vehicle, cycle, engine="compiled", **kw))
    if case == "charge_limit":
        assert np.min(a.series["battery_current_A"]) == pytest.approx(-5.0 * vehicle.battery.cells_in_parallel)


def _shared_inputs(vehicle, cycle, size):
    """The arguments of run_row_shared / claim_chunks for one run of every series (as qss_kernel.run)."""
    T = float(vehicle.battery.temperature_C)
    P, shares, bt, has_bms, tc, mt, extra = qss_pack._parameters(vehicle, 1, T, vehicle.battery.initial_soc_pct)
    v_c, a_c, g_c, dt = qss_pack.cycle_arrays(cycle)
    n = len(v_c)
    slot = np.arange(len(qk.SERIES), dtype=np.int64)
    out = np.full((len(qk.SERIES), 1, n), np.nan)
    sa, cy = np.empty((qk.N_FIELDS, len(shares), qk.RING * size)), np.empty((4, qk.RING * size))
    ctl = np.zeros(qk.CTL_DONE + -(-n // size), dtype=np.int64)
    claim = (P[0], shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, True, ctl, size, 0)
    row = (P[0], shares, v_c, a_c, g_c, dt, bt, has_bms, tc, mt, slot, True, out, sa, cy, np.zeros(6), ctl, size, 0)
    names = {f"loss_stage{i + 1}_W": f"loss_{s}_W" for i, s in enumerate(extra["stage_names"])}
    return claim, row, out, names


@pytest.mark.parametrize("helper_first", [False, True])
def test_either_thread_alone_gives_the_same_series(monkeypatch, boomer, boomer_ramp, helper_first):
    """The caller with no helper at all (it claims every chunk), and a helper that filled the whole
    ring before the caller started (it then waits for the caller to free a slot, the caller runs
    its SOC recursion on those chunks): both the serial series."""
    ref = _serial(monkeypatch, boomer, boomer_ramp)
    claim, row, out, names = _shared_inputs(boomer, boomer_ramp, 64)
    ctl, done = claim[12], []
    if helper_first:
        helper = threading.Thread(target=lambda: done.append(qk.claim_chunks(*claim)))
        helper.start()
        deadline = time.monotonic() + 60.0
        while ctl[qk.CTL_DONE + qk.RING - 1] == 0 and time.monotonic() < deadline:
            time.sleep(0.001)
        assert ctl[qk.CTL_DONE + qk.RING] == 0  # the ring is full: the helper waits for the caller
    qk.run_row_shared(*row)
    if helper_first:
        helper.join(60.0)
        assert done and done[0] >= qk.RING
    assert row[15][0] == 0  # status: the pack delivered
    for j, name in enumerate(qk.SERIES):
        assert np.array_equal(out[j, 0], ref.series[names.get(name, name)]), name


def test_shared_run_raises_the_serial_error(monkeypatch, boomer, slope_route):
    tiny = with_values(boomer, {"battery.cells_in_parallel": 1, "battery.cell.capacity_Ah": 1.0,
                                "battery.cell.max_discharge_current_A": 1e6, "battery.cells_in_series": 20})
    with pytest.raises(BatteryLimitError) as serial:
        _serial(monkeypatch, tiny, slope_route)
    with pytest.raises(BatteryLimitError) as shared:
        simulate_qss(tiny, slope_route, engine="compiled")
    assert str(shared.value) == str(serial.value)
    assert simulate_qss(boomer, slope_route, engine="compiled").series  # the helper is still usable


def test_worker_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("RIGENERGY_THREADS", "1")
    assert not worker.available()
    monkeypatch.setenv("RIGENERGY_THREADS", "2")
    monkeypatch.setattr(worker.os, "cpu_count", lambda: 1)
    assert not worker.available()


def test_atomic_fetch_add_from_two_threads():
    """Two threads adding 1 to one counter 200 000 times each end at 400 000 only if the add is
    atomic (a plain read-modify-write loses increments when the threads overlap); every value
    returned is distinct."""
    import numba

    @numba.njit(nogil=True)
    def hammer(ctl, seen, n):
        for i in range(n):
            seen[i] = atomic.fetch_add(ctl, 0, 1)

    n = 200_000
    ctl = np.zeros(1, dtype=np.int64)
    seen = [np.empty(n, dtype=np.int64) for _ in range(2)]
    hammer(np.zeros(1, dtype=np.int64), seen[0], 1)  # compile first
    threads = [threading.Thread(target=hammer, args=(ctl, s, n)) for s in seen]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert ctl[0] == 2 * n
    values = np.concatenate(seen)
    assert len(np.unique(values)) == 2 * n and values.min() == 0 and values.max() == 2 * n - 1


def test_atomic_load_and_store():
    import numba

    @numba.njit
    def roundtrip(a):
        atomic.store_release(a, 1, 7)
        got = atomic.load_acquire(a, 1), atomic.fetch_add(a, 1, 5), a[1]
        return got + (atomic.compare_exchange(a, 1, 11, 0), atomic.compare_exchange(a, 1, 12, 3), a[1])

    a = np.zeros(3, dtype=np.int64)
    assert roundtrip(a) == (7, 7, 12, False, True, 3) and a.tolist() == [0, 3, 0]
    with pytest.raises(Exception, match="int64"):
        roundtrip(np.zeros(3))


def test_worker_runs_jobs_in_order_and_survives_a_failing_one():
    done = []
    event = threading.Event()

    def boom():
        raise RuntimeError("a failing job")

    worker.submit(boom, ())
    worker.submit(done.append, (1,))
    worker.submit(lambda: (done.append(2), event.set()), ())
    assert event.wait(10.0)
    assert done == [1, 2]


def test_worker_is_replaced_in_a_forked_child(boomer, slope_route):
    """A child forked after the helper started gets its own helper (threads do not survive a fork)
    and the same numbers."""
    import multiprocessing as mp

    first = simulate_qss(boomer, slope_route, engine="compiled")  # the parent's helper is running
    assert worker._state["pid"] == os.getpid()
    with mp.get_context("fork").Pool(1) as pool:
        energy, helper_pid, child_pid = pool.apply(_child_energy, (boomer, slope_route))
    assert helper_pid == child_pid != os.getpid()  # the child's own helper
    assert energy == float(np.sum(first.series["battery_internal_power_W"] * first.dt_s))


def _child_energy(vehicle, cycle):
    r = simulate_qss(vehicle, cycle, engine="compiled")
    return float(np.sum(r.series["battery_internal_power_W"] * r.dt_s)), worker._state["pid"], os.getpid()


def test_constant_series_are_shared_read_only_views(boomer, slope_route):
    """The compiled result's series the kernel does not write (cycle, auxiliaries, DC-DC, absent
    stages) are made once per cycle and auxiliary load and cannot be written into; another
    auxiliary load gets its own."""
    a = simulate_qss(boomer, slope_route, engine="compiled")
    b = simulate_qss(boomer, slope_route, engine="compiled")
    n = len(slope_route.dt_s)
    for k in ("aux_power_W", "loss_dcdc_W", "speed_mps", "accel_mps2", "grade", "loss_planetary_W"):
        assert a.series[k] is b.series[k] and a.series[k].shape == (n,) and not a.series[k].flags.writeable, k
    assert np.all(a.series["loss_planetary_W"] == 0.0)
    assert np.all(a.series["aux_power_W"] == boomer.aux_power_W)
    assert np.allclose(a.series["loss_dcdc_W"], boomer.aux_power_W * (1 / boomer.dcdc_efficiency - 1))
    assert np.array_equal(a.series["speed_mps"], slope_route.mean_speed_mps)
    other = simulate_qss(with_values(boomer, {"aux_power_W": 2 * boomer.aux_power_W}), slope_route, engine="compiled")
    assert np.all(other.series["aux_power_W"] == 2 * boomer.aux_power_W)
