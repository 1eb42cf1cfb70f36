"""Dynamic model (issue 17) on the 45-minute boomer cycle (dt = 10 ms, 270 000 steps): one vehicle,
a batch of 100 parameter sets (target <= 2 s on 2 cores; the process CPU time is printed too, the
wall time depends on what else the machine runs), and the scaling of the cost with the cycle
length (100 to 1 000 s) and the batch size (10 to 100): exponents <= 1.05. Before/after: the same
kernel as plain Python (its uncompiled ``py_func``) on the first 60 s, extrapolated to 45 minutes."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

# first: _common sets the job environment before numpy is imported
from _common import ROOT, cpu_time, exponent, goal, interleaved, median_time, report, save

import numpy as np


def main() -> list[dict]:
    import numba

    from rigenergy.simulation import dynamic
    from rigenergy.simulation.cycle import Cycle, load_cycle
    from rigenergy.parameters.vehicle import batched, load_vehicle

    v = load_vehicle(ROOT / "config/vehicles/boomer.yaml")
    c = load_cycle(ROOT / "config/cycles/boomer_ramp.yaml")
    rows = []
    t0 = time.perf_counter()
    dynamic.simulate_dynamic(v, c)
    print(f"first call (compile or load the numba cache): {time.perf_counter() - t0:.2f} s")
    single = median_time(lambda: dynamic.simulate_dynamic(v, c), 5)
    rows.append(report("dynamic single, 45 min, dt 10 ms", single, 2.0))
    rng = np.random.default_rng(20261212)
    vb, n = batched(v, {"mass_kg": rng.uniform(11000, 14000, 100),
                        "driveline.transmission.coulomb_friction_Nm": rng.uniform(2, 20, 100)})
    dynamic.simulate_dynamic(vb, c, batch=n)
    runs = [cpu_time(lambda: dynamic.simulate_dynamic(vb, c, batch=n)) for _ in range(3)]
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    threads = numba.get_num_threads()
    steps = n * int(round(c.duration_s / v.dynamic_dt_s))
    rows.append(goal("dynamic batch of 100, 45 min", wall, 2.0,
                     note=f"(process CPU {cpu:.2f} s on {threads} threads: {cpu / threads:.2f} s if the cores were free; "
                          f"{cpu / steps * 1e9:.0f} ns CPU per step, {steps / 1e6:.0f} M steps)"))
    rows[-1]["cpu_s"] = cpu
    rows[-1]["cpu_ns_per_step"] = cpu / steps * 1e9

    # ---- scaling in cycle length (100-1000 s, batch 10) and batch size (10-100, 300 s)
    def cut(seconds):
        k = int(round(seconds / (c.time_s[1] - c.time_s[0]))) + 1
        return Cycle(c.name, c.time_s[:k], c.speed_mps[:k], c.grade[:k])

    lengths = (100, 300, 1000)
    v10, n10 = batched(v, {"mass_kg": rng.uniform(11000, 14000, 10)})
    tl = interleaved({s: (lambda s=s, cy=cut(s): dynamic.simulate_dynamic(v10, cy, batch=n10)) for s in lengths}, 3)
    sizes = (10, 30, 100)
    vbs = {s: batched(v, {"mass_kg": rng.uniform(11000, 14000, s)}) for s in sizes}
    c300 = cut(300)
    tb = interleaved({s: (lambda s=s: dynamic.simulate_dynamic(vbs[s][0], c300, batch=vbs[s][1])) for s in sizes}, 3)
    rows.append(goal("dynamic scaling exponent in cycle length (100-1000 s, batch 10)",
                     exponent(lengths, [statistics.median(tl[s]) for s in lengths]), 1.05, unit=""))
    rows.append(goal("dynamic scaling exponent in batch size (10-100, 300 s)",
                     exponent(sizes, [statistics.median(tb[s]) for s in sizes]), 1.05, unit=""))

    # before: the identical kernel as a plain Python loop (numba disabled: a child process with
    # NUMBA_DISABLE_JIT=1, else the step functions the loop calls would run compiled), first 60 s
    code = ("import sys, time; sys.path.insert(0, %r); import bench_dynamic as b; "
            "print(b._time_python(60.0))" % str(ROOT / "benchmarks"))
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    py_60 = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                 check=True).stdout.split()[-1])
    py_45 = py_60 * c.duration_s / 60.0
    rows.append(report("dynamic single as plain Python (extrapolated)", py_45, None,
                       speedup_of_numba=round(py_45 / single, 1)))
    return rows


def _time_python(seconds: float) -> float:
    """Seconds of the kernel's Python source on the first ``seconds`` of the boomer duty (run with
    NUMBA_DISABLE_JIT=1)."""
    from rigenergy.simulation import dynamic, dynamic_kernel as kernel
    from rigenergy.simulation.cycle import Cycle, load_cycle
    from rigenergy.parameters.vehicle import load_vehicle

    v = load_vehicle(ROOT / "config/vehicles/boomer.yaml")
    c = load_cycle(ROOT / "config/cycles/boomer_ramp.yaml")
    k = int(round(seconds / (c.time_s[1] - c.time_s[0]))) + 1
    short = Cycle(c.name, c.time_s[:k], c.speed_mps[:k], c.grade[:k])
    t = time.perf_counter()
    _run_python(dynamic, kernel, v, short)
    return time.perf_counter() - t


def _run_python(dynamic, kernel, vehicle, cycle):
    """Call the kernel's Python source once (no numba) with the same inputs simulate_dynamic builds."""
    dt = vehicle.dynamic_dt_s
    n_sub = int(round((cycle.time_s[1] - cycle.time_s[0]) / dt))
    n_out = int(np.floor(cycle.duration_s / (n_sub * dt) + 1e-9))
    t = cycle.time_s[0] + dt * np.arange(n_out * n_sub + 1)
    v_ref = np.interp(t, cycle.time_s, cycle.speed_mps)
    a_ref = np.append(np.diff(v_ref) / dt, 0.0)
    idx = np.clip(np.searchsorted(cycle.time_s, t, side="right") - 1, 0, len(cycle.grade) - 1)
    P, _, emap = dynamic.parameter_matrix(vehicle, 1)
    tc = vehicle.driveline.torque_converter
    b = vehicle.battery
    ts, tt, tz = emap.kernel_arrays()
    out = np.zeros((n_out, len(dynamic.SIGNALS)))
    tab = kernel.tables(tc.speed_ratio, tc.torque_ratio, tc.capacity_factor, b.ocv_soc_pct, b.ocv_cell_V,
                        b.r_temperature_C, b.r_soc_pct, b.r_cell_mOhm, ts, tt, tz, False)
    getattr(kernel._run_one, "py_func", kernel._run_one)(P[0], v_ref, a_ref, cycle.grade[idx], dt, n_sub, tab, out, np.zeros(len(dynamic.SIGNALS)))

if __name__ == "__main__":
    save(main(), "bench_dynamic")
