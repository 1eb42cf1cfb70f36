"""Transmission estimation on the shipped test-track log (tv-track-01): GA with population 50 and
100 generations (target < 30 s on 2 cores), SLSQP (target < 3 s), and the GA+SLSQP hybrid, which
must reach the GA's objective within 1 % in under a third of the GA's time. Ratios to the thesis'
AMESim times (Table 4.1: GA 2 h 23 min, NLPQL 59 s) are printed too."""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time

from _common import ROOT, goal, report, save

THESIS_GA_S = 2 * 3600 + 23 * 60
THESIS_NLPQL_S = 59.0


def main() -> list[dict]:
    from rigenergy.study.estimation.transmission import (EstimationSettings, GASettings, TransmissionProblem, fit_ga, fit_hybrid,
                                      fit_slsqp, transmission_data)
    from rigenergy.study.ingest.clean import clean_log
    from rigenergy.study.ingest.logfile import read_log
    from rigenergy.study.ingest.manifest import read_manifest
    from rigenergy.study.ingest.settings import IngestSettings

    entry = {e.id: e for e in read_manifest(ROOT / "data/raw", ROOT / "config/vehicles")}["tv-track-01"]
    table, _ = clean_log(read_log(entry.file), entry.vehicle, IngestSettings())
    st = EstimationSettings()
    data = [transmission_data(table, entry.vehicle, entry.id, st.min_interval_samples, st.closing_samples)]
    problem = TransmissionProblem(data, entry.vehicle, st.substeps)
    problem.evaluate([[1.0, 10.0, 0.05]])  # compile (or load the numba cache) outside the timings
    rows = []
    ga_settings = GASettings(pop_size=max(50, st.ga.pop_size), n_gen=max(100, st.ga.n_gen), seed=st.ga.seed)
    t = time.perf_counter()
    ga = fit_ga(problem, st.bounds, ga_settings)
    t_ga = time.perf_counter() - t
    rows.append(report("GA, population 50 x 100 generations", t_ga, 30.0, evaluations=ga["evaluations"],
                       ratio_to_thesis_GA=f"{t_ga / THESIS_GA_S:.5f}"))
    t = time.perf_counter()
    sl = fit_slsqp(problem, st.bounds, st.slsqp.starts[0], st.slsqp)
    t_sl = time.perf_counter() - t
    rows.append(report("SLSQP from the low start", t_sl, 3.0, evaluations=sl["evaluations"],
                       ratio_to_thesis_NLPQL=f"{t_sl / THESIS_NLPQL_S:.4f}"))
    t = time.perf_counter()
    hy = fit_hybrid(problem, st.bounds, st.hybrid_ga, st.slsqp)
    t_hy = time.perf_counter() - t
    within = hy["objective"] <= ga["objective"] * 1.01
    rows.append(report("GA+SLSQP hybrid", t_hy, t_ga / 3.0, evaluations=hy["evaluations"],
                       objective_vs_GA=f"{hy['objective'] / ga['objective']:.4f}", within_1pct_of_GA=within))

    # ---- issue 17: GA <= 2 s, the whole command <= 4 s, the objective maps <= 20 % of it or on request.
    # Wall time is the goal; CPU time (process, all threads) is printed beside it: on the shared
    # machine the wall time moves with the load, the CPU time much less.
    import resource

    from rigenergy.study.estimation.transmission import estimate_transmission

    ga_times, ga_cpu = [t_ga], []
    for _ in range(2):
        t, c = time.perf_counter(), time.process_time()
        fit_ga(problem, st.bounds, ga_settings)
        ga_times.append(time.perf_counter() - t)
        ga_cpu.append(time.process_time() - c)
    rows.append(goal("estimation: GA optimiser (population 50 x 100 generations)", statistics.median(ga_times), 2.0,
                     note=f"CPU {statistics.median(ga_cpu):.2f} s"))
    # the maps (and their basin test) are computed only where they are drawn: the rule
    # estimate_transmission; the command writes none and skips them
    t_rule, t_nomaps = [], []
    for _ in range(2):
        t = time.process_time()
        estimate_transmission(data, entry.vehicle, st)
        t_rule.append(time.process_time() - t)
        t = time.process_time()
        estimate_transmission(data, entry.vehicle, st, maps=False)
        t_nomaps.append(time.process_time() - t)
    t_maps = max(statistics.median(t_rule) - statistics.median(t_nomaps), 0.0)
    cmd_times, cmd_cpu = [], []
    with tempfile.TemporaryDirectory(prefix="bench_est_") as tmp:
        for i in range(3):
            t = time.perf_counter()
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([sys.executable, "-c", "from rigenergy.cli import main; import sys; sys.exit(main())",
                            "estimate-transmission", "--raw", str(ROOT / "data/raw"), "--log", "tv-track-01",
                            "--out", f"{tmp}/{i}", "--config", str(ROOT / "config/config.yaml"),
                            "--vehicles", str(ROOT / "config/vehicles")], check=True, capture_output=True)
            cmd_times.append(time.perf_counter() - t)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cmd_cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    t_cmd = statistics.median(cmd_times)
    rows.append(goal("estimation: whole `rigenergy estimate-transmission` command", t_cmd, 4.0,
                     note=f"CPU {statistics.median(cmd_cpu):.2f} s"))
    # the command computes no map: they are computed only on request (the rule, which draws them),
    # which is how the goal "maps <= 20 % of the command or on request" is met; their share of the
    # rule's estimate is printed for information
    rows.append(report(f"maps + basin test ({st.map_points}^2 x 2), CPU, in the rule", t_maps, None,
                       share_of_the_rules_estimate=f"{t_maps / statistics.median(t_rule):.2f}",
                       in_the_command="none (on request only)"))
    return rows


if __name__ == "__main__":
    save(main(), "bench_estimation")
