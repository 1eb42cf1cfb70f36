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

import numpy as np
import pytest

from rigenergy.errors import BatteryLimitError
from rigenergy.numerics import atomic, worker
from rigenergy.parameters.vehicle import with_values
from rigenergy.simulation import qss_driver as drv
from rigenergy.simulation import qss_kernel as qk
from rigenergy.simulation import qss_pack
from rigenergy.simulation.cycle import Cycle
from rigenergy.simulation.qss import simulate_qss

SUBMIT = worker.submit  # the helper's own submit (tests wrap it)


def _descent(seconds=150.0, grade=-0.14):
    t = np.arange(int(seconds * 10) + 1) / 10.0
    v = np.minimum(10.0 / 3.6, np.minimum(0.4 * t, 0.4 * (t[-1] - t)))
    return Cycle("descent", t, v, np.full_like(t, grade))


def _serial(monkeypatch, vehicle, cycle, **kw):
    with monkeypatch.context() as m:
        m.setattr(worker, "available", lambda: False)  # as RIGENERGY_THREADS=1 or one usable CPU
        return simulate_qss(vehicle, cycle, engine="compiled", **kw)


def _assert_identical(a, b):
    assert list(a.series) == list(b.series)
    for k in a.series:
        assert np.array_equal(np.asarray(a.series[k]), np.asarray(b.series[k])), k


def _hub(v):
    from rigenergy.components.driveline import for_configuration
    from rigenergy.parameters.vehicle import LossModel, Motor

    motor = Motor(max_torque_Nm=8000.0, max_power_W=40000.0, max_speed_rpm=400.0, rotor_inertia_kgm2=0.5,
                  mass_kg=200.0, loss_model=LossModel(1e-4, 2.0, 0.0, 50.0))
    return for_configuration(v, "hub", motor=motor)


def _hub_planetary(v):
    from rigenergy.components.driveline import for_configuration
    from rigenergy.parameters.vehicle import Planetary

    return for_configuration(v, "hub_planetary", planetary=Planetary(ring_teeth=84, sun_teeth=21, efficiency=0.97))


REGEN_CUT = lambda v: dict(soc0_pct=v["boomer"].controller.regen_soc_max_pct + 0.5)  # noqa: E731
CASES = {
    "duty": lambda v: (v["boomer"], "boomer_ramp.yaml", {}),
    "bms_cold": lambda v: (v["test_vehicle"], "slope_route.yaml", dict(battery_temperature_C=-2.0)),
    # regeneration cut above regen_soc_max_pct: the SOC pass changes torques, so the speculative
    # forward accounting of those chunks is redone
    "regen_cut": lambda v: (v["boomer"], None, REGEN_CUT(v)),
    # the pack's charge limit binds: bisection of the regen torque in the SOC pass
    "charge_limit": lambda v: (with_values(v["boomer"], {"battery.cell.max_charge_current_A": 5.0}), None, {}),
    "hub": lambda v: (_hub(v["boomer"]), "slope_route.yaml", {}),  # four branches
    "hub_regen_cut": lambda v: (_hub(v["boomer"]), None, REGEN_CUT(v)),
    "hub_planetary": lambda v: (_hub_planetary(v["boomer"]), "slope_route.yaml", {}),
    "other_vehicle": lambda v: (v["arbitrary_vehicle"], "track_shuttle.csv", {}),
    "keep_no_forward": lambda v: (v["boomer"], "boomer_ramp.yaml",
                                  dict(keep=("battery_internal_power_W", "soc_pct", "speed_mps"))),
    "keep_forward": lambda v: (v["boomer"], None, dict(keep=("brake_power_W", "loss_gearbox_W", "battery_current_A"),
                                                      **REGEN_CUT(v))),
}


@pytest.fixture
def helper_counts(monkeypatch):
    """The chunks the helper thread filled in each shared run of the test (claim_chunks' return
    values, recorded on the helper thread), and no job of the helper failed."""
    counts = []
    submit = worker.submit

    def recording(fn, args):
        submit(lambda *a: counts.append(fn(*a)), args)

    monkeypatch.setattr(worker, "submit", recording)
    _always_shared(monkeypatch)
    return counts


def _always_shared(monkeypatch):
    """The shared run for every single run of the test: also on a one-CPU machine, and without the
    back-off after a run that waited long for the helper (a loaded machine), neither a new one nor
    one left pending by an earlier test's compiled runs (a CI run under load failed so: the first
    four cases' 24 runs were all serial)."""
    monkeypatch.setattr(worker, "available", lambda: True)
    monkeypatch.setattr(drv, "BACKOFF_RUNS", 0)
    monkeypatch.setattr(drv, "_backoff", dict(drv._backoff, runs=0))


def _wait_for_the_helper(timeout_s=30.0):
    """Block until the helper thread has run every job queued before this call."""
    event = threading.Event()
    SUBMIT(event.set, ())
    assert event.wait(timeout_s), "the helper thread did not come back"


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("chunk", [64, 2048])
def test_shared_run_equals_the_serial_kernel(monkeypatch, vehicles, cycles, helper_counts, caplog, case, chunk):
    vehicle, cname, kw = CASES[case](vehicles)
    cycle = cycles[cname] if cname else _descent()
    monkeypatch.setattr(qk, "CHUNK", chunk)
    a = _serial(monkeypatch, vehicle, cycle, **kw)
    runs = 3 if chunk == 2048 else 6
    for _ in range(runs):  # the split between the threads differs from run to run; the numbers may not
        _assert_identical(a, simulate_qss(vehicle, cycle, engine="compiled", **kw))
    _wait_for_the_helper()
    assert not [r for r in caplog.records if r.name == worker.__name__], "a helper job failed"
    if -(-len(cycle.dt_s) // chunk) > 1:  # one chunk: the run is serial
        assert len(helper_counts) == runs  # every shared run gave the helper its job, none failed
    if case == "charge_limit":
        assert np.min(a.series["battery_current_A"]) == pytest.approx(-5.0 * vehicle.battery.cells_in_parallel)


def test_the_helper_fills_chunks(monkeypatch, boomer, boomer_ramp, helper_counts):
    """The helper does take part: on the 45-min duty in 64-interval chunks (422 chunks, about a
    millisecond of the caller's work per run, longer than the helper's wake-up) it fills chunks in
    some of 20 runs. (On a short cycle the caller may finish before the helper wakes, every time.)"""
    monkeypatch.setattr(qk, "CHUNK", 64)
    ref = _serial(monkeypatch, boomer, boomer_ramp)
    for _ in range(20):
        _assert_identical(ref, simulate_qss(boomer, boomer_ramp, engine="compiled"))
    _wait_for_the_helper()
    assert len(helper_counts) == 20 and sum(helper_counts) > 0, helper_counts


def _shared_inputs(vehicle, cycle, size):
    """The arguments of run_row_shared / claim_chunks for one run of every series (as qss_kernel.run)."""
    T = float(vehicle.battery.temperature_C)
    P, shares, bt, has_bms, tc, mt, extra = qss_pack._parameters(vehicle, 1, T, vehicle.battery.initial_soc_pct)
    v_c, a_c, g_c, dt = qss_pack.cycle_arrays(cycle)
    n = len(v_c)
    slot = np.arange(len(qk.SERIES), dtype=np.int64)
    out = np.full((len(qk.SERIES), 1, n), np.nan)
    width = min(qk.RING, -(-n // size)) * size
    sa, cy = np.empty((qk.N_FIELDS, len(shares), width)), np.empty((4, width))
    ctl = np.zeros(qk.CTL_DONE + -(-n // size), dtype=np.int64)
    claim = (P[0], shares, v_c, a_c, g_c, tc, mt, sa, cy, out, slot, True, ctl, size, 0, np.zeros(1, dtype=np.int64))
    row = (P[0], shares, v_c, a_c, g_c, dt, bt, has_bms, tc, mt, slot, True, out, sa, cy, np.zeros(7), ctl, size, 0)
    names = {f"loss_stage{i + 1}_W": f"loss_{s}_W" for i, s in enumerate(extra["stage_names"])}
    return claim, row, out, names


@pytest.mark.parametrize("helper_first", [False, True])
def test_either_thread_alone_gives_the_same_series(monkeypatch, boomer, boomer_ramp, helper_first):
    """The caller with no helper at all (it claims every chunk), and a helper that filled the whole
    ring before the caller started (it then finds the ring full and leaves the rest to the caller,
    who runs its SOC recursion on the helper's chunks first): both the serial series."""
    ref = _serial(monkeypatch, boomer, boomer_ramp)
    claim, row, out, names = _shared_inputs(boomer, boomer_ramp, 64)
    ctl, done = claim[12], []
    helper = threading.Thread(target=lambda: done.append(qk.claim_chunks(*claim)), daemon=True)
    try:
        if helper_first:
            helper.start()
            helper.join(60.0)
            assert done == [qk.RING]  # it filled the ring, and left when no slot came free
            assert ctl[qk.CTL_DONE + qk.RING - 1] == 1 and ctl[qk.CTL_DONE + qk.RING] == 0
            assert claim[-1][0] == 1  # and counted it
        qk.run_row_shared(*row)
    finally:
        qk.close_shared(ctl)
    assert row[15][0] == 0  # status: the pack delivered
    for j, name in enumerate(qk.SERIES):
        assert np.array_equal(out[j, 0], ref.series[names.get(name, name)]), name


def test_close_stops_a_helper_at_once(boomer, boomer_ramp):
    """A caller that leaves early (an error, an interrupt: qss_kernel.run closes the run in a
    finally) releases a helper that waits for a slot: it returns without filling more."""
    claim, _, _, _ = _shared_inputs(boomer, boomer_ramp, 64)
    ctl, done = claim[12], []
    qk.close_shared(ctl)
    helper = threading.Thread(target=lambda: done.append(qk.claim_chunks(*claim)), daemon=True)
    helper.start()
    helper.join(60.0)
    assert done == [0] and not ctl[qk.CTL_DONE:].any()


@pytest.mark.parametrize("chunk", [64, 2048])
def test_shared_run_raises_the_serial_error(monkeypatch, boomer, slope_route, helper_counts, chunk):
    """The pack cannot deliver in the first chunk: the same error as the serial kernel, and the
    helper (which may have claimed chunks further on) is released and runs the next job."""
    tiny = with_values(boomer, {"battery.cells_in_parallel": 1, "battery.cell.capacity_Ah": 1.0,
                                "battery.cell.max_discharge_current_A": 1e6, "battery.cells_in_series": 20})
    monkeypatch.setattr(qk, "CHUNK", chunk)
    with pytest.raises(BatteryLimitError) as serial:
        _serial(monkeypatch, tiny, slope_route)
    with pytest.raises(BatteryLimitError) as shared:
        simulate_qss(tiny, slope_route, engine="compiled")
    assert str(shared.value) == str(serial.value)
    _wait_for_the_helper(5.0)  # not spinning on the failed run
    assert len(helper_counts) == 1


def test_worker_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("RIGENERGY_THREADS", "1")
    assert not worker.available()
    monkeypatch.setenv("RIGENERGY_THREADS", "2")
    monkeypatch.setattr(worker.os, "sched_getaffinity", lambda pid: {1})  # taskset, a cpuset, a batch job
    assert worker.usable_cpus() == 1 and not worker.available()
    monkeypatch.setattr(worker.os, "sched_getaffinity", lambda pid: {0, 1})
    assert worker.available() and drv._shared(2)
    assert not drv._shared(1)  # one chunk: nothing to share
    import numba

    monkeypatch.setattr(numba.config, "DISABLE_JIT", True)  # the atomics need compiled code
    assert not drv._shared(2)


def test_atomic_fetch_add_from_two_threads():
    """Two threads adding 1 to one counter 200 000 times each end at 400 000 only if the add is
    atomic (a plain read-modify-write loses increments when the threads overlap); every value
    returned is distinct."""
    import numba

    @numba.njit(nogil=True)
    def hammer(ctl, seen, n):
        atomic.fetch_add(ctl, 1, 1)
        while atomic.load_acquire(ctl, 1) < 2:  # both threads start hammering together
            pass
        for i in range(n):
            seen[i] = atomic.fetch_add(ctl, 0, 1)

    n = 200_000
    ctl = np.zeros(2, dtype=np.int64)
    seen = [np.empty(n, dtype=np.int64) for _ in range(2)]
    hammer(np.array([0, 1], dtype=np.int64), seen[0], 1)  # compile first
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


def test_worker_is_replaced_in_a_forked_child(monkeypatch, boomer, slope_route):
    """A child forked after the helper started gets its own helper (threads do not survive a fork)
    and the same numbers."""
    import multiprocessing as mp

    _always_shared(monkeypatch)  # inherited by the forked child
    first = simulate_qss(boomer, slope_route, engine="compiled")  # the parent's helper is running
    _wait_for_the_helper()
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


def test_batched_dcdc_efficiency_with_one_auxiliary_load(boomer, slope_route):
    """A batch over the DC-DC efficiency (the auxiliary load one number): the DC-DC loss per row,
    as the numpy engine gives it."""
    from rigenergy.parameters.vehicle import batched

    vb, _ = batched(boomer, {"dcdc_efficiency": np.array([0.9, 0.95])})
    a = simulate_qss(vb, slope_route, engine="compiled")
    b = simulate_qss(vb, slope_route)
    assert a.series["loss_dcdc_W"].shape == (2, len(slope_route.dt_s))
    np.testing.assert_allclose(a.series["loss_dcdc_W"], b.series["loss_dcdc_W"], rtol=1e-12)
    np.testing.assert_allclose(a.series["loss_dcdc_W"][:, 0], boomer.aux_power_W * (1 / np.array([0.9, 0.95]) - 1))


def test_a_run_that_waited_long_for_the_helper_backs_off(monkeypatch, boomer, slope_route):
    """A shared run in which the caller waited more than WAIT_LIMIT checks for the helper (its
    thread descheduled: the other core is busy) makes the next BACKOFF_RUNS runs serial, then the
    runs are shared again; the numbers are the same throughout."""
    monkeypatch.setattr(worker, "available", lambda: True)
    monkeypatch.setattr(drv, "_backoff", dict(drv._backoff, runs=0))
    monkeypatch.setattr(drv, "WAIT_LIMIT", -1.0)  # any run counts as one that waited too long
    first = simulate_qss(boomer, slope_route, engine="compiled")
    assert drv._backoff["runs"] == drv.BACKOFF_RUNS
    calls = []
    monkeypatch.setattr(qk, "run_row_shared", lambda *a: calls.append(1) or qk.run_row(0, *a[:13], np.empty(
        (qk.N_FIELDS, len(a[1]), min(qk.CHUNK, len(a[2])))), np.empty((4, min(qk.CHUNK, len(a[2])))), a[15]))
    for _ in range(drv.BACKOFF_RUNS):
        _assert_identical(first, simulate_qss(boomer, slope_route, engine="compiled"))
    assert not calls and drv._backoff["runs"] == 0
    simulate_qss(boomer, slope_route, engine="compiled")
    assert calls == [1]


def test_the_first_shared_run_in_a_process_does_not_back_off(boomer, slope_route):
    """A fresh process: the first compiled run loads the shared functions (from the numba cache, or
    compiles them) while the helper only loads its code, so no back-off follows and the second run
    is shared, with the same numbers. (A subprocess: this process has long loaded them.)"""
    import subprocess
    import sys

    code = f"""
import threading
import numpy as np
from rigenergy.numerics import worker
worker.available = lambda: True
from rigenergy.parameters.vehicle import load_vehicle
from rigenergy.simulation.cycle import load_cycle
from rigenergy.simulation.qss import simulate_qss
from rigenergy.simulation import qss_driver as drv
v, c = load_vehicle({str(boomer.source)!r}), load_cycle({str(slope_route.source)!r})
submitted = []
submit = worker.submit
worker.submit = lambda fn, args: (submitted.append(int(args[12][0])), submit(fn, args))
a = simulate_qss(v, c, engine="compiled")
done = threading.Event()
submit(done.set, ())
assert done.wait(600)
assert drv._backoff["runs"] == 0, drv._backoff
b = simulate_qss(v, c, engine="compiled")
assert submitted[0] > 0 and submitted[-1] == 0, submitted  # warm-up (a closed run), then a real one
assert all(np.array_equal(a.series[k], b.series[k]) for k in a.series)
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
