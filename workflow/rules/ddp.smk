# Speed-trajectory optimisation by deterministic dynamic programming (docs/ddp.md)
# [thesis 3.10, 4.6]: the cases of config `ddp.cases` in one job (one import, one kernel compile),
# writing results/ddp/<case>/trajectory.csv, summary.json and the figures below per case.

DDP = config["ddp"]
#: The figures of every case (rigenergy.study.ddp.figures.FIGURES) and their report captions.
DDP_FIGURES = {
    "speed": "speed and grade over distance",
    "soc": "SOC over distance",
    "limits": "power, torque, acceleration and current against their limits",
    "efficiency_map": "operating points on the efficiency map",
    "energy_per_metre": "energy per distance at constant speed",
    "comparison": "energy against the alternatives",
}


def _ddp_route(case):
    """The route file of a case: a key of `cycles`, else a path."""
    route = DDP["cases"][case]["route"]
    return config["cycles"].get(route, route)


def _ddp_motor_maps():
    """The motors' efficiency-map CSVs that the cases' vehicle files name (so that edits rerun)."""
    import yaml

    out = set()
    for vehicle in sorted({c["vehicle"] for c in DDP["cases"].values()}):
        path = Path(config["vehicles"][vehicle])
        emf = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("motor", {}).get("efficiency_map_file")
        if emf:
            out.add(str(path.parent / emf))
    return sorted(out)


def _ddp_check():
    for case, c in DDP["cases"].items():
        if c["vehicle"] not in config["vehicles"]:
            refuse(f"{CONFIG_FILE}: key 'ddp.cases.{case}.vehicle': {c['vehicle']!r} is not a key of vehicles "
                                f"(expected one of {sorted(config['vehicles'])})")
        if c["route"] not in config["cycles"] and not Path(c["route"]).is_file():
            refuse(f"{CONFIG_FILE}: key 'ddp.cases.{case}.route': {c['route']!r} is neither a key of cycles "
                                f"nor a file")


_ddp_check()


def ddp_options(case):
    """The DDPOptions mapping of a case: the shared grid, overridden by the case's own keys."""
    own = {k: v for k, v in DDP["cases"][case].items() if k not in ("vehicle", "route")}
    return {**DDP["grid"], **own}


def ddp_targets():
    """Every output of every case."""
    files = ["trajectory.csv", "summary.json", *(f"{name}.png" for name in DDP_FIGURES)]
    return [f"results/ddp/{case}/{f}" for case in sorted(DDP["cases"]) for f in files]


def ddp_jobs():
    """Case -> what the batch job needs (rigenergy.study.ddp.stage.run_cases)."""
    return {case: {"vehicle": config["vehicles"][DDP["cases"][case]["vehicle"]], "route": _ddp_route(case),
                   "options": ddp_options(case), "trajectory": f"results/ddp/{case}/trajectory.csv",
                   "summary": f"results/ddp/{case}/summary.json",
                   "figures": {name: f"results/ddp/{case}/{name}.png" for name in DDP_FIGURES}}
            for case in sorted(DDP["cases"])}


def _ddp_outputs():
    """Every output of every case; the figures flagged for Snakemake's own report, per case."""
    out = []
    for case, job in ddp_jobs().items():
        out += [job["trajectory"], job["summary"]]
        out += [report(path, caption=f"../report/ddp_{name}.rst", category="Speed optimisation (DDP)",
                       subcategory=case, labels={"case": case, "figure": DDP_FIGURES[name]})
                for name, path in job["figures"].items()]
    return out


if DDP["cases"]:

    rule ddp:
        """Every case in one job (one import and one kernel compile for all): optimal speed (and gear)
        of each case over its route; the constant-speed drive of the same trip time (and, 2-DOF, every
        fixed gear) for comparison. An edit of one case's inputs reruns the job (all cases)."""
        priority: 5  # the longest job off the critical path: started before the short ones, not last
        input:
            motor_maps=_ddp_motor_maps(),
            vehicles=sorted({config["vehicles"][c["vehicle"]] for c in DDP["cases"].values()}),
            routes=sorted({_ddp_route(case) for case in DDP["cases"]}),
            code=library_modules("study.ddp.stage", "study.ddp.figures", "io.rule"),
        output:
            _ddp_outputs(),
        params:
            cases=ddp_jobs(),
        log:
            "results/logs/ddp.log",
        benchmark:
            "results/benchmarks/ddp.tsv"
        script:
            "../scripts/ddp.py"


localrules:
    ddp_all,


rule ddp_all:
    """Every case of the speed optimisation (`snakemake --cores 2 ddp_all`)."""
    input:
        ddp_targets(),
