"""Quasi-static model (issue 17), against the bare numpy road-load model of _reference.py in the
same process and the same rounds:

- one 45-minute boomer run at 10 Hz: <= 1.5x the road-load model on the same cycle (wall time),
  measured for the compiled engine (``simulate_qss(engine="compiled")``, every series kept; on
  a machine with two CPUs its SOC-independent work is shared with a helper thread, so the process
  CPU ratio, printed beside it, is larger than the wall ratio); beside it the same run on one
  thread (``RIGENERGY_THREADS=1``), the run keeping one series and the numpy engine; the numba
  import and the kernel's cache load measured apart in a fresh interpreter;
- a batch of 1 000 parameter sets at 1 Hz, asking only for the battery's internal power
  (``simulate_qss(keep=...)``, as the design studies do): <= 0.5 s, <= 0.5 GB peak (tracemalloc,
  in a run of its own), and not slower than a loop of 1 000 single calls;
- scaling: cost ~ cycle length^p and ~ batch size^p from 100 to 1 000, p <= 1.05.

The allocator tuning of rigenergy._alloc is on, as in the command line and the rule jobs.
"""

from __future__ import annotations

import statistics
import sys
import tracemalloc

# first: _common sets the job environment before numpy is imported
from _common import ROOT, cpu_time, exponent, goal, interleaved, report, save

import numpy as np
import yaml


KEEP = ("battery_internal_power_W",)


def main() -> list[dict]:
    from rigenergy import _alloc
    from rigenergy.parameters.vehicle import batched, load_vehicle, with_values
    from rigenergy.simulation.cycle import Cycle, load_cycle
    from rigenergy.simulation.qss import simulate_qss
    import _reference as ref

    _alloc.tune()
    v = load_vehicle(ROOT / "config/vehicles/boomer.yaml")
    c10 = load_cycle(ROOT / "config/cycles/boomer_ramp.yaml")
    p = ref.params_from_vehicle(yaml.safe_load((ROOT / "config/vehicles/boomer.yaml").read_text()))
    rows = []

    # ---- the compiled engine's one-off costs, apart from run time: numba's import and the kernel's
    # load from its cache (or its compilation, on an empty cache), in a fresh interpreter
    load = _kernel_load_s()
    rows.append(report("  (compiled engine: numba import, fresh process)", load[0], None))
    rows.append(report("  (compiled engine: kernel import + load + first call)", load[1], None,
                       note="cache load, or compilation on an empty cache"))

    # ---- single run vs the textbook model, interleaved (31 rounds): the compiled engine is the goal,
    # the numpy engine (the cold command's) is reported beside it
    single = {"compiled": lambda: simulate_qss(v, c10, engine="compiled"),
              "compiled, one thread": lambda: _one_thread(lambda: simulate_qss(v, c10, engine="compiled")),
              "numpy": lambda: simulate_qss(v, c10),
              "compiled, one series": lambda: simulate_qss(v, c10, engine="compiled", keep=KEEP),
              "ref": lambda: ref.road_load_model(c10.time_s, c10.speed_mps, c10.grade, p)}
    t = interleaved(single, 31, warmup=3)
    q, qn, r = statistics.median(t["compiled"]), statistics.median(t["numpy"]), statistics.median(t["ref"])
    q1 = statistics.median(t["compiled, one series"])
    qs = statistics.median(t["compiled, one thread"])
    cpu = _interleaved_cpu({k: single[k] for k in ("compiled", "compiled, one thread", "compiled, one series", "ref")},
                           31)
    rows.append(report("qss single, 45 min @ 10 Hz, numpy engine (not the goal)", qn, None, samples=len(c10.time_s),
                       ratio_to_reference=qn / r))
    rows.append(report("qss single, 45 min @ 10 Hz, compiled engine", q, None, samples=len(c10.time_s),
                       cpu_ratio_to_reference=round(cpu["compiled"] / cpu["ref"], 3)))
    rows.append(report("  (compiled, one thread: RIGENERGY_THREADS=1)", qs, None, ratio_to_reference=round(qs / r, 3),
                       cpu_ratio_to_reference=round(cpu["compiled, one thread"] / cpu["ref"], 3)))
    rows.append(report("  (compiled, keep=battery_internal_power_W only)", q1, None, ratio_to_reference=round(q1 / r, 3),
                       cpu_ratio_to_reference=round(cpu["compiled, one series"] / cpu["ref"], 3)))
    from rigenergy.simulation import qss_driver

    rows.append(goal("QSS single 45 min @ 10 Hz (engine='compiled')", q, 1.5, reference=r,
                     ref_name="bare numpy road load", note=f"(process CPU ratio {cpu['compiled'] / cpu['ref']:.3f}: "
                     f"two threads on a two-CPU machine; back-offs to one thread: {qss_driver._backoff['count']}; "
                     f"helper left a full ring: {int(qss_driver._backoff['health'][0])})"))

    # ---- batch of 1000 at 1 Hz, only the battery's internal power, vs a loop of single calls
    c1 = c10.resampled(1.0)
    rng = np.random.default_rng(20261212)
    n = 1000
    vals = {"mass_kg": rng.uniform(11000, 14000, n), "rolling_resistance": rng.uniform(0.02, 0.04, n),
            "aux_power_W": rng.uniform(3000, 9000, n)}
    vb, _ = batched(v, vals)
    singles = [with_values(v, {k: float(a[i]) for k, a in vals.items()}) for i in range(n)]
    batch = lambda: simulate_qss(vb, c1, keep=KEEP).energy_J(KEEP[0])  # noqa: E731
    loop = lambda: [simulate_qss(s, c1, keep=KEEP).energy_J(KEEP[0]) for s in singles]  # noqa: E731
    assert np.array_equal(np.ravel(batch()), np.ravel(loop())), "batch and loop disagree"
    t = interleaved({"batch": batch, "loop": loop}, 5)
    b, lp = statistics.median(t["batch"]), statistics.median(t["loop"])
    cpu = statistics.median(cpu_time(batch)[1] for _ in range(3))
    rows.append(goal("QSS batch 1000 @ 1 Hz (keep=battery_internal_power_W)", b, 0.5,
                     note=f"(process CPU {cpu:.3f} s, one thread)"))
    rows.append(goal("QSS batch 1000 vs a loop of 1000 single calls", b, 1.0, reference=lp, ref_name="loop of singles"))
    bc = statistics.median(interleaved({"c": lambda: simulate_qss(vb, c1, keep=KEEP, engine="compiled")}, 5)["c"])
    rows.append(report("  (for comparison: the batch with engine='compiled', rows in parallel)", bc, None))
    tracemalloc.start()
    batch()
    peak = tracemalloc.get_traced_memory()[1] / 1e9
    tracemalloc.stop()
    rows.append(goal("QSS batch 1000 @ 1 Hz peak memory (tracemalloc)", peak, 0.5, unit="GB"))
    tracemalloc.start()
    simulate_qss(vb, c1)
    peak_all = tracemalloc.get_traced_memory()[1] / 1e9
    tracemalloc.stop()
    print(f"  (for comparison: every series kept, peak {peak_all:.3f} GB)", flush=True)
    rows.append({"benchmark": "  (for comparison: every series kept, peak GB)", "peak_GB": peak_all})

    # ---- scaling: cycle length and batch size from 100 to 1000
    def cycle_of(n_s):
        return Cycle("c", c1.time_s[:n_s + 1], c1.speed_mps[:n_s + 1], c1.grade[:n_s + 1])

    sizes = (100, 300, 1000)
    cyc = {s: cycle_of(s) for s in sizes}
    vb1000, _ = batched(v, {"mass_kg": rng.uniform(11000, 14000, 1000)})
    vbs = {s: batched(v, {"mass_kg": vb1000.mass_kg[:s, 0]})[0] for s in sizes}
    c_len = cycle_of(1000)
    tl = interleaved({s: (lambda s=s: simulate_qss(vb1000, cyc[s], keep=KEEP)) for s in sizes}, 5)
    tb = interleaved({s: (lambda s=s: simulate_qss(vbs[s], c_len, keep=KEEP)) for s in sizes}, 5)
    p_len = exponent(sizes, [statistics.median(tl[s]) for s in sizes])
    p_b = exponent(sizes, [statistics.median(tb[s]) for s in sizes])
    rows.append(goal("QSS scaling exponent in cycle length (100-1000 s, batch 1000)", p_len, 1.05, unit=""))
    rows.append(goal("QSS scaling exponent in batch size (100-1000, 1000 s)", p_b, 1.05, unit=""))
    return rows


def _one_thread(fn):
    """``fn()`` with the compiled engine's helper thread turned off (its serial kernel)."""
    import os

    old = os.environ.get("RIGENERGY_THREADS")
    os.environ["RIGENERGY_THREADS"] = "1"
    try:
        return fn()
    finally:
        if old is None:
            del os.environ["RIGENERGY_THREADS"]
        else:
            os.environ["RIGENERGY_THREADS"] = old


def _interleaved_cpu(fns: dict, rounds: int) -> dict:
    """{name: median process CPU seconds} with the functions called in turn in every round."""
    import time

    out = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            c = time.process_time()
            fn()
            out[k].append(time.process_time() - c)
    return {k: statistics.median(x) for k, x in out.items()}


_LOAD: list = []


def _kernel_load_s() -> tuple[float, float]:
    """(numba import, kernel module import + first call) seconds in a fresh interpreter (measured once)."""
    if not _LOAD:
        import json
        import os
        import subprocess

        code = ("import json, time; t0 = time.perf_counter(); import numba; t1 = time.perf_counter();"
                "from rigenergy.parameters.vehicle import load_vehicle; from rigenergy.simulation.cycle import load_cycle;"
                "from rigenergy.simulation.qss import simulate_qss;"
                f"v = load_vehicle({str(ROOT / 'config/vehicles/boomer.yaml')!r});"
                f"c = load_cycle({str(ROOT / 'config/cycles/slope_route.yaml')!r}); t2 = time.perf_counter();"
                "simulate_qss(v, c, engine='compiled'); t3 = time.perf_counter();"
                "print(json.dumps([t1 - t0, t3 - t2]))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=os.environ)
        _LOAD.extend(json.loads(out.stdout.strip().splitlines()[-1]))
    return _LOAD[0], _LOAD[1]


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "benchmarks"))
    save(main(), "bench_qss")
