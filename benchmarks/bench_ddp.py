"""Speed optimisation by dynamic programming (rigenergy.study.ddp) on a 1.9 km route at 2 m steps
(950 stages) with 400 speed points, in both backends (numpy, compiled numba kernel):

- one DP sweep (the backward recursion over all stages and the forward pass): target < 0.2 s;
- a full bisection on the trip time (cost tables, the multiplier search until the time limit is
  met; the limit is set to 90 % of the unconstrained trip time so that it binds): target < 5 s;
- the 2-DOF problem (speed and gear) with 3 gears, the same bisection: target < 10 s.

Seconds are medians of repeated runs; ns per transition divides by the transitions evaluated
(stages x gears x 400^2 per sweep; the 2-DOF state space has (400 x 3)^2 pairs per stage, which
the separable recursion never enumerates). The complete ``optimise`` (two SOC passes, outputs,
constant-speed comparison) is shown too.
"""

from __future__ import annotations

# first: _common sets the job environment before numpy is imported
from _common import ROOT, exponent, goal, interleaved, median_time, report, save

import numpy as np

import statistics
import subprocess
import sys

import yaml


#: 1.9 km: climbs, descents and flats with speed limits (m, %, km/h)
SECTIONS = [(300, 14, 8), (200, 0, 10), (250, -10, 8), (150, 5, 10), (300, -14, 8), (200, 0, 10), (300, 8, 10),
            (200, -5, 10)]
GEARS = (5.0, 3.5, 2.2)


def main() -> list[dict]:
    from rigenergy.simulation.cycle import route_from_sections
    from rigenergy.study.ddp.optimise import optimise
    from rigenergy.study.ddp.options import DDPOptions
    from rigenergy.study.ddp.solver import Problem
    from rigenergy.parameters.vehicle import load_vehicle

    route = route_from_sections([{"length_m": a, "grade_pct": b, "max_speed_kmh": c} for a, b, c in SECTIONS],
                                "bench_1900m")
    boomer = load_vehicle(ROOT / "config/vehicles/boomer.yaml")
    test_vehicle = load_vehicle(ROOT / "config/vehicles/test_vehicle.yaml")
    rows = []
    for backend in ("numba", "numpy"):
        base = dict(ds_m=2.0, n_speeds=400, auxiliaries=False, soc_passes=1, backend=backend)
        p = Problem(boomer, route, DDPOptions(**base))
        p.build(np.full(p.stages.n, 95.0))
        free = p.solve(0.0)  # also compiles the kernel
        n_tr = p.stages.n * 400 ** 2
        t = median_time(lambda: p.solve(0.0), 7)
        rows.append(report(f"ddp sweep, 950 stages x 400^2 [{backend}]", t, 0.2, stages=p.stages.n,
                           ns_per_transition=round(t / n_tr * 1e9, 3)))

        def limit(vehicle, **extra):
            """90 % of the unconstrained trip time, so that the limit binds."""
            q = Problem(vehicle, route, DDPOptions(**base, **extra))
            q.build(np.full(q.stages.n, 95.0))
            return 0.9 * q.solve(0.0).trip_time_s

        def bisection(vehicle, t_max, **extra):
            q = Problem(vehicle, route, DDPOptions(max_trip_time_s=t_max, **base, **extra))
            q.build(np.full(q.stages.n, 95.0))
            sol, n = q.solve_time_limited(t_max)
            assert sol.lam > 0 and sol.trip_time_s <= t_max
            return q, sol, n

        t_max = 0.9 * free.trip_time_s
        q, sol, n = bisection(boomer, t_max)
        t = median_time(lambda: bisection(boomer, t_max), 3, warmup=0)
        rows.append(report(f"ddp bisection on trip time, 1-DOF [{backend}]", t, 5.0, sweeps=n,
                           lambda_W=round(sol.lam, 1), build_s=round(q.build_s, 3),
                           ns_per_transition=round(t / (n * n_tr) * 1e9, 3)))
        gears = dict(gear_ratios=GEARS, shift_penalty_J=5000.0)
        t_gear = limit(test_vehicle, **gears)
        q, sol, n = bisection(test_vehicle, t_gear, **gears)
        t = median_time(lambda: bisection(test_vehicle, t_gear, **gears), 3 if backend == "numba" else 1, warmup=0)
        rows.append(report(f"ddp 2-DOF (3 gears) bisection [{backend}]", t, 10.0, sweeps=n, shifts=sol.shifts,
                           lambda_W=round(sol.lam, 1), build_s=round(q.build_s, 3),
                           ns_per_transition=round(t / (n * len(GEARS) * n_tr) * 1e9, 3)))
        if backend == "numba":
            o = DDPOptions(ds_m=2.0, n_speeds=400, max_trip_time_s=t_max, auxiliaries=False)
            t = median_time(lambda: optimise(boomer, route, o, curves=False), 3, warmup=0)
            rows.append(report(f"ddp optimise() complete, 1-DOF, 2 SOC passes [{backend}]", t, 5.0))
    rows += goals(boomer, route)
    return rows


def goals(boomer, route) -> list[dict]:
    """Issue 17: the complete solve (optimise: SOC passes, bisection, outputs) against the numpy
    oracle of _reference.py on the same route and speed grid, interleaved, for a limit that does
    not bind and one that does (90 % of each solver's own unconstrained trip time); the numba
    cache load apart (a new process); the sweep's cost in N_v (exponent <= 2)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import _reference as ref
    from rigenergy.study.ddp.optimise import optimise
    from rigenergy.study.ddp.options import DDPOptions
    from rigenergy.study.ddp.solver import Problem

    rows = []
    code = ("import time; t = time.perf_counter(); from rigenergy.study.ddp import kernel; "
            "kernel._numba_kernel(); import numba; print(time.perf_counter() - t)")
    loads = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
             for _ in range(3)]
    rows.append(report("ddp numba import + kernel cache load (new process, not solver time)",
                       statistics.median(loads), None))
    p = ref.params_from_vehicle(yaml.safe_load((ROOT / "config/vehicles/boomer.yaml").read_text()))
    base = dict(ds_m=2.0, n_speeds=400, auxiliaries=False)
    q = Problem(boomer, route, DDPOptions(**base, soc_passes=1))
    q.build(np.full(q.stages.n, 95.0))
    t_free = q.solve(0.0).trip_time_s
    v, grades, vmax = q.v, q.stages.grade, q.stages.node_vmax_mps
    optimise(boomer, route, DDPOptions(**base), curves=False)  # the kernel loaded outside the timings
    for label, t_max, frac in (("non-binding", None, None), ("binding", 0.9 * t_free, 0.9)):
        t = interleaved({"rig": lambda: optimise(boomer, route, DDPOptions(**base, max_trip_time_s=t_max), curves=False),
                         "oracle": lambda: ref.ddp_oracle(v, 2.0, grades, vmax, p, frac)}, 3, warmup=0)
        rows.append(goal(f"DDP full solve (optimise, 400 speeds, 950 stages), {label} limit",
                         statistics.median(t["rig"]), 1.0, reference=statistics.median(t["oracle"]),
                         ref_name="numpy oracle"))
    nvs = (100, 200, 400)
    probs = {}
    for nv in nvs:
        pr = Problem(boomer, route, DDPOptions(ds_m=2.0, n_speeds=nv, auxiliaries=False, soc_passes=1))
        pr.build(np.full(pr.stages.n, 95.0))
        pr.solve(0.0)
        probs[nv] = pr
    t = interleaved({nv: (lambda nv=nv: probs[nv].solve(0.0)) for nv in nvs}, 5)
    rows.append(goal("DDP sweep cost exponent in N_v (100-400 speeds)",
                     exponent(nvs, [statistics.median(t[nv]) for nv in nvs]), 2.0, unit=""))
    return rows


if __name__ == "__main__":
    save(main(), "bench_ddp")
