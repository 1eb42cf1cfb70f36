"""Benchmark of the discrepancy workflow: the shipped logs (time, findings vs truth) and the full
evaluation matrix (time and the issue's target figures). `--calibrate N` runs N effect-free
seeds and prints the largest held-out gain of any candidate (the margin must exceed it).

    .venv/bin/python benchmarks/bench_discrepancy.py [--shipped-only] [--calibrate 12] [--out FILE]
"""

import argparse
import json
import time
from pathlib import Path

import yaml

from rigenergy import discrepancy as dsc
from rigenergy import discrepancy_eval as ev


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--shipped-only", action="store_true")
    p.add_argument("--calibrate", type=int, default=0)
    p.add_argument("--reduced", action="store_true")
    p.add_argument("--out")
    a = p.parse_args()
    truth = yaml.safe_load(Path("data/rig_truth/shipped.yaml").read_text())
    t0 = time.perf_counter()
    trans = "results/estimation/transmission.json" if Path("results/estimation/transmission.json").is_file() else None
    f = dsc.run_raw("data/raw", "/tmp/bench_discrepancy", settings=dsc.Settings(), transmission_path=trans)
    print(f"shipped logs: {time.perf_counter() - t0:.1f} s (analysis {f['seconds']:.1f} s), verdict {f['verdict']}")
    for e in f["effects"]:
        tm = truth["effects"].get(e["id"], {}).get("magnitude")
        print(f"  {e['id']}: {e['value']:.4g} +/- {e['uncertainty']:.2g} (truth {tm})")
    print(f"  truth: {sorted(truth['effects'])}")
    if a.calibrate:
        cases = [{"name": f"free_{s}", "kind": "effect_free", "effects": {}, "seed": s, "left_out": []}
                 for s in range(1001, 1001 + a.calibrate)]
        s0 = dsc.Settings(margin=0.0, max_effects=1)
        gains, excess = [], {}
        for c in cases:
            r = ev.run_case(c, "/tmp/bench_dsc_cal", False, s0)["result"]
            gains.append(max(x["gain"] for x in r["candidates_scored"][0]))
            for lf in r["logs"].values():
                for sig, s in lf["signals"].items():
                    excess.setdefault(sig, []).append(s["excess_before"])
        print(f"calibration on {len(cases)} effect-free seeds: largest held-out gain {max(gains):.4f} "
              f"(all: {[round(g, 4) for g in gains]}); largest excess per signal "
              f"{ {k: round(max(v), 2) for k, v in excess.items()} }")
    if not a.shipped_only:
        t0 = time.perf_counter()
        out = ev.evaluate(dsc.Settings(), reduced=a.reduced,
                          progress=lambda r: print(f"  {r['case']['name']}: {[e['id'] for e in r['result']['effects']]} "
                                                   f"{r['result']['verdict']} ({r['seconds']:.1f} s)", flush=True))
        print(f"evaluation matrix: {time.perf_counter() - t0:.0f} s")
        print(json.dumps(out["targets"], indent=1))
        if a.out:
            Path(a.out).write_text(json.dumps(out, indent=1, sort_keys=True, default=float))


if __name__ == "__main__":
    main()
