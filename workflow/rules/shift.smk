# A whole shift of the rig (docs/shift.md) [thesis 6.3.1, 6.3.3]: energy, heat, limits and ageing of
# the shift in config `shift`, optimal charging by DP, pack x charger sizing, and the speed under a
# random ventilation wind by stochastic DP. Results in results/shift/.

SHIFT = config["shift"]
SHIFT_DIR = "results/shift"
#: The figures (rigenergy.study.shift.figures.FIGURES) and their report captions.
SHIFT_FIGURES = {
    "timeline": "SOC, pack and motor temperatures, grid and battery power over the shift",
    "feasibility": "pack x charger feasibility map",
    "charging": "charging policies compared",
    "ageing": "battery ageing per shift",
    "wind": "speed under a random ventilation wind",
}


def _shift_settings():
    """The stage's settings mapping: config shift (minus its files) and the design stage's SOC window."""
    own = {k: v for k, v in SHIFT.items() if k not in ("vehicle", "shift")}
    bat = config["design"]["battery"]
    return {**own, "soc_min_pct": bat["soc_min_pct"], "soc_max_pct": bat["soc_max_pct"]}


def _shift_cycles():
    """The cycle files the shift's tram legs name (rule inputs, so that an edit reruns)."""
    import yaml

    path = Path(SHIFT["shift"])
    data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    out = []
    for p in data.get("periods", []):
        if p.get("kind") == "tram" and "cycle" in p:
            here = path.parent / p["cycle"]
            out.append(str(here if here.is_file() else Path(p["cycle"])))
    return sorted(set(out))


def _shift_check():
    if SHIFT["vehicle"] not in config["vehicles"]:
        raise WorkflowError(f"config: shift.vehicle = {SHIFT['vehicle']!r} is not a key of vehicles "
                            f"(expected one of {sorted(config['vehicles'])})")
    if not Path(SHIFT["shift"]).is_file():
        raise WorkflowError(f"config: shift.shift = {SHIFT['shift']!r} is not a file")


_shift_check()


def shift_targets():
    """Every output of the shift stage."""
    files = ["summary.json", "charging.json", "timeseries_full.parquet", "timeseries_dp.parquet", "sizing.json",
             "wind.json", "wind_profiles.parquet", *(f"{name}.png" for name in SHIFT_FIGURES)]
    return [f"{SHIFT_DIR}/{f}" for f in files]


rule shift:
    """The shift at full charging power and with the DP's charging (ledger, heat, ageing)."""
    input:
        vehicle=config["vehicles"][SHIFT["vehicle"]],
        shift=SHIFT["shift"],
        cycles=_shift_cycles(),
        code=library_modules("study.shift.stage", "io.files"),
    output:
        summary=f"{SHIFT_DIR}/summary.json",
        charging=f"{SHIFT_DIR}/charging.json",
        timeseries_full=f"{SHIFT_DIR}/timeseries_full.parquet",
        timeseries_dp=f"{SHIFT_DIR}/timeseries_dp.parquet",
    params:
        settings=_shift_settings(),
    log:
        "results/logs/shift/shift.log",
    benchmark:
        "results/benchmarks/shift/shift.tsv"
    script:
        "../scripts/shift.py"


rule shift_sizing:
    """Pack (whole subpacks of the design catalogue) x charger rating: which carry the shift."""
    priority: 5  # one of the three longest jobs off the critical path: started before the short ones
    input:
        vehicle=config["vehicles"][SHIFT["vehicle"]],
        shift=SHIFT["shift"],
        cycles=_shift_cycles(),
        code=library_modules("study.shift.sizing", "io.files"),
    output:
        sizing=f"{SHIFT_DIR}/sizing.json",
    params:
        settings=_shift_settings(),
        subpacks=config["design"]["battery"]["subpacks"],
        installed_pack_mass_kg=config["design"]["battery"]["installed_pack_mass_kg"],
    log:
        "results/logs/shift/sizing.log",
    benchmark:
        "results/benchmarks/shift/sizing.tsv"
    script:
        "../scripts/shift_sizing.py"


rule shift_wind:
    """Stochastic DP of the speed with the ventilation air as a Markov chain of wind states."""
    input:
        vehicle=config["vehicles"][SHIFT["vehicle"]],
        route=SHIFT["wind"]["route"],
        code=library_modules("study.shift.wind", "io.files"),
    output:
        wind=f"{SHIFT_DIR}/wind.json",
        profiles=f"{SHIFT_DIR}/wind_profiles.parquet",
    params:
        settings=_shift_settings(),
    log:
        "results/logs/shift/wind.log",
    benchmark:
        "results/benchmarks/shift/wind.tsv"
    script:
        "../scripts/shift_wind.py"


rule shift_figures:
    """The shift stage's figures, from its result files only."""
    input:
        summary=f"{SHIFT_DIR}/summary.json",
        charging=f"{SHIFT_DIR}/charging.json",
        timeseries_full=f"{SHIFT_DIR}/timeseries_full.parquet",
        timeseries_dp=f"{SHIFT_DIR}/timeseries_dp.parquet",
        sizing=f"{SHIFT_DIR}/sizing.json",
        wind=f"{SHIFT_DIR}/wind.json",
        wind_profiles=f"{SHIFT_DIR}/wind_profiles.parquet",
        code=library_modules("study.shift.figures"),
    output:
        **{name: report(f"{SHIFT_DIR}/{name}.png", caption="../report/shift.rst", category="Shift",
                        labels={"figure": cap}) for name, cap in SHIFT_FIGURES.items()},
    log:
        "results/logs/shift/figures.log",
    benchmark:
        "results/benchmarks/shift/figures.tsv"
    script:
        "../scripts/shift_figures.py"


localrules:
    shift_figures,
    shift_all,


rule shift_all:
    """Every output of the shift stage (`snakemake --cores 2 shift_all`)."""
    input:
        shift_targets(),
