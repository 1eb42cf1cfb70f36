# Stage 3: design studies for the boomer (docs/design.md) [thesis 3.4-3.9, 4.4, 4.5]:
# scale_to_boomer -> size_battery -> motor_requirements -> compare_configurations, optimise_gear;
# sensitivity on the scaled boomer. Every rule reads the scaled parameter set
# (results/boomer/parameters.json) and the design target's vehicle file.

DESIGN = config["design"]


def _design_check():
    for key in ("source_vehicle", "vehicle"):
        if DESIGN[key] not in config["vehicles"]:
            refuse(f"{CONFIG_FILE}: key 'design.{key}': {DESIGN[key]!r} is not a key of vehicles")
    for c in [DESIGN["cycle"], *DESIGN["configurations"]["cycles"]]:
        if c not in config["cycles"]:
            refuse(f"{CONFIG_FILE}: key 'design': cycle {c!r} is not a key of cycles")


_design_check()
DESIGN_VEHICLE = config["vehicles"][DESIGN["vehicle"]]
DESIGN_CYCLE = config["cycles"][DESIGN["cycle"]]
SCALED = "results/boomer/parameters.json"
BATTERY = "results/sizing/battery.json"
REQUIREMENTS = "results/sizing/motor_requirements.json"


def design_targets():
    """Every output of the design studies (JSON and figures)."""
    return [SCALED, "results/sensitivity/local.json", "results/sensitivity/global.json",
            "results/sensitivity/local.png", "results/sensitivity/global.png", BATTERY, "results/sizing/battery.png",
            REQUIREMENTS, "results/sizing/motor_requirements.png", "results/configurations/summary.json",
            "results/configurations/energy.png", "results/configurations/operating_points.png",
            "results/configurations/robustness.png", "results/configurations/scaling.png", "results/gear/summary.json", "results/gear/slsqp_history.png",
            "results/gear/objective_sweep.png", "results/gear/before_after.png", "results/gear/pareto.png",
            "results/design/reconciliation.json"]


def _transmission_input(wildcards):
    """The estimated transmission when the config asks for it (one line: design.transmission_source)."""
    if DESIGN["transmission_source"] == "estimation" and FIT_LOGS:  # no logs: the config's values
        return {"transmission": "results/estimation/transmission.json"}
    return {}


rule scale_to_boomer:
    """The boomer parameter set: friction carried over from the test vehicle, inertia scaled with
    the wheel constant C (3.1); records where each value came from."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        unpack(_transmission_input),
        source=config["vehicles"][DESIGN["source_vehicle"]],
        target=DESIGN_VEHICLE,
        code=library_modules("study.design.scaling", "io.rule"),
    output:
        SCALED,
    params:
        scaling=DESIGN["scaling"],
    log:
        "results/logs/design/scale_to_boomer.log",
    benchmark:
        "results/benchmarks/design/scale_to_boomer.tsv"
    script:
        "../scripts/scale_to_boomer.py"


rule sensitivity:
    """Local S_p (2.37) with the thesis' +50 % steps and a small step; Sobol indices (SALib), of the
    design boomer (scaled, sized pack, sized central motor)."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        battery=BATTERY,
        requirements=REQUIREMENTS,
        cycle=DESIGN_CYCLE,
        code=library_modules("study.design.sensitivity", "io.rule"),
    output:
        local="results/sensitivity/local.json",
        glob="results/sensitivity/global.json",
        local_figure=report("results/sensitivity/local.png", caption="../report/design_sensitivity_local.rst",
                            category="Design", subcategory="Sensitivity"),
        global_figure=report("results/sensitivity/global.png", caption="../report/design_sensitivity_global.rst",
                             category="Design", subcategory="Sensitivity"),
    params:
        cfg=DESIGN["sensitivity"],
        seed=DESIGN["seed"],
    log:
        "results/logs/design/sensitivity.log",
    benchmark:
        "results/benchmarks/design/sensitivity.tsv"
    script:
        "../scripts/sensitivity.py"


rule size_battery:
    """Whole subpacks for the duty cycle (SOC window, margin), the mass fixed point, pack checks."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        cycle=DESIGN_CYCLE,
        code=library_modules("study.design.battery_sizing", "io.rule"),
    output:
        summary=BATTERY,
        figure=report("results/sizing/battery.png", caption="../report/design_battery.rst",
                      category="Design", subcategory="Sizing"),
    params:
        battery=DESIGN["battery"],
    log:
        "results/logs/design/size_battery.log",
    benchmark:
        "results/benchmarks/design/size_battery.tsv"
    script:
        "../scripts/size_battery.py"


rule motor_requirements:
    """(2.20)-(2.24), the duty demand, the sized motor and the gear bounds (2.29) per configuration."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        battery=BATTERY,
        cycle=DESIGN_CYCLE,
        code=library_modules("study.design.motor_sizing", "io.rule"),
    output:
        summary=REQUIREMENTS,
        figure=report("results/sizing/motor_requirements.png", caption="../report/design_motor_requirements.rst",
                      category="Design", subcategory="Sizing"),
    params:
        requirements=DESIGN["requirements"],
        configurations=DESIGN["configurations"]["list"],
    log:
        "results/logs/design/motor_requirements.log",
    benchmark:
        "results/benchmarks/design/motor_requirements.tsv"
    script:
        "../scripts/motor_requirements.py"


rule compare_configurations:
    """Energy, efficiency, losses, mass and motor operating points per configuration and cycle;
    the share of sampled parameter sets in which each configuration wins."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        battery=BATTERY,
        requirements=REQUIREMENTS,
        cycles=[config["cycles"][c] for c in DESIGN["configurations"]["cycles"]],
        motors=sorted(set(DESIGN["configurations"]["catalogue"].values())),
        code=library_modules("study.design.configurations", "io.rule"),
    output:
        summary="results/configurations/summary.json",
        energy=report("results/configurations/energy.png", caption="../report/design_configurations.rst",
                      category="Design", subcategory="Configurations"),
        operating_points=report("results/configurations/operating_points.png",
                                caption="../report/design_operating_points.rst", category="Design",
                                subcategory="Configurations"),
        robustness=report("results/configurations/robustness.png", caption="../report/design_robustness.rst",
                          category="Design", subcategory="Configurations"),
        scaling=report("results/configurations/scaling.png", caption="../report/design_scaling.rst",
                       category="Design", subcategory="Configurations"),
    params:
        cfg=DESIGN["configurations"],
        seed=DESIGN["seed"],
    log:
        "results/logs/design/compare_configurations.log",
    benchmark:
        "results/benchmarks/design/compare_configurations.tsv"
    script:
        "../scripts/compare_configurations.py"


rule optimise_gear:
    """Gear ratio by objective (3.7) under (3.8)-(3.16): SLSQP history, sweep, GA cross-check,
    before/after; NSGA-II front of energy against motor peak torque."""
    priority: 10  # a chain of six jobs after the estimation: started early, so that it does not end the run alone
    input:
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        battery=BATTERY,
        requirements=REQUIREMENTS,
        cycle=DESIGN_CYCLE,
        code=library_modules("study.design.gear", "io.rule"),
    output:
        summary="results/gear/summary.json",
        history=report("results/gear/slsqp_history.png", caption="../report/design_gear_history.rst",
                       category="Design", subcategory="Gear ratio"),
        sweep=report("results/gear/objective_sweep.png", caption="../report/design_gear_sweep.rst",
                     category="Design", subcategory="Gear ratio"),
        before_after=report("results/gear/before_after.png", caption="../report/design_gear_before_after.rst",
                            category="Design", subcategory="Gear ratio"),
        pareto=report("results/gear/pareto.png", caption="../report/design_gear_pareto.rst",
                      category="Design", subcategory="Gear ratio"),
    params:
        gear=DESIGN["gear"],
        requirements=DESIGN["requirements"],
        battery=DESIGN["battery"],
        seed=DESIGN["seed"],
    log:
        "results/logs/design/optimise_gear.log",
    benchmark:
        "results/benchmarks/design/optimise_gear.tsv"
    script:
        "../scripts/optimise_gear.py"


def _reconcile_inputs(wildcards):
    """The result files whose boomer numbers the reconciliation compares (those that exist in this config)."""
    files = {"simulate_qss": duty_summaries()["qss"], "simulate_dynamic": duty_summaries()["dynamic"],
             "sensitivity": "results/sensitivity/local.json", "battery": BATTERY, "requirements": REQUIREMENTS,
             "configurations": "results/configurations/summary.json", "gear": "results/gear/summary.json"}
    if "boomer" in config["ddp"]["cases"]:
        files["ddp"] = "results/ddp/boomer/summary.json"
    if INGEST_IDS:
        files["discrepancy"] = "results/discrepancy/findings.json"
    return files


rule reconcile_design:
    """One boomer, many numbers: energy, mass and pack per report section and why any differs."""
    input:
        unpack(_reconcile_inputs),
        vehicle=DESIGN_VEHICLE,
        scaled=SCALED,
        validation=[f"results/validation/battery/{log}.json" for log in BATTERY_LOGS],
        code=library_modules("study.design.reconcile", "io.rule"),
    output:
        "results/design/reconciliation.json",
    params:
        cycle=DESIGN["cycle"],
        gear_resample_Hz=DESIGN["gear"]["resample_Hz"],
        logs=list(BATTERY_LOGS),
    log:
        "results/logs/design/reconcile_design.log",
    benchmark:
        "results/benchmarks/design/reconcile_design.tsv"
    script:
        "../scripts/reconcile_design.py"
