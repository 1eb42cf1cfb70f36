# Study configuration of the rigenergy Snakemake workflow (validated against
# src/rigenergy/io/schemas/config.schema.yaml, which also fills the defaults). Paths are relative to the
# repository root, where `snakemake` is run.

# Vehicle parameter sets: name -> vehicle file (schema src/rigenergy/io/schemas/vehicle.schema.yaml).
# The name is the {vehicle} wildcard of the result files.
vehicles:
  test_vehicle: config/vehicles/test_vehicle.yaml            # the available test vehicle of the thesis
  boomer: config/vehicles/boomer.yaml                        # Boomer-class face-drilling rig [T 3.4]
  arbitrary_vehicle: config/vehicles/arbitrary_vehicle.yaml  # arbitrary vehicle of the speed optimisation [T 4.6]

# Drive cycles: name -> cycle file (YAML segments or route, or CSV time series).
# The name is the {cycle} wildcard of the result files.
cycles:
  boomer_ramp: config/cycles/boomer_ramp.yaml      # boomer duty: 8 min at 5 km/h on 14 %, 1 min rest, 45 min
  slope_route: config/cycles/slope_route.yaml      # uphill, flat, downhill, flat route
  track_shuttle: config/cycles/track_shuttle.csv   # test-track shuttle, time series

# The duty cycle whose energy breakdown leads the report (both modes are shown).
duty:
  vehicle: boomer        # a key of `vehicles`
  cycle: boomer_ramp     # a key of `cycles`

# Simulation runs: each gives results/simulate/{vehicle}__{cycle}__{mode}.json and .parquet.
# mode is `qss` (quasi-static, backward) or `dynamic` (forward, with driver controller).
# The duty (vehicle and cycle above) must be listed in both modes.
simulate:
  - {vehicle: boomer, cycle: boomer_ramp, mode: qss}
  - {vehicle: boomer, cycle: boomer_ramp, mode: dynamic}
  - {vehicle: boomer, cycle: slope_route, mode: qss}
  - {vehicle: test_vehicle, cycle: track_shuttle, mode: qss}
  - {vehicle: test_vehicle, cycle: slope_route, mode: qss}
  - {vehicle: arbitrary_vehicle, cycle: slope_route, mode: qss}

# Trace-miss policy (docs/reliability.md): a run whose powertrain cannot follow its cycle (motor
# torque or speed beyond its envelope in qss; the vehicle more than speed_tolerance_kmh off the
# cycle's speed in dynamic mode, for longer than time_tolerance_s) is refused, naming the time and
# the limiting component; accept_miss: true accepts it and reports the shortfall (`trace_miss`).
# Applies to the simulate runs and the sweep points. Defaults (rigenergy.simulation.trace):
# trace:
#   accept_miss: false
#   speed_tolerance_kmh: 2.0   # dynamic mode
#   time_tolerance_s: 1.0
#   torque_tolerance: 0.02     # qss: relative excess over the motor's envelope

# The HTML report (reports/report.html).
report:
  title: "Battery-electric drill rigs: energy study"   # heading and <title> of the report

# The discrepancy stage (rule discrepancy, docs/discrepancy.md): names the effects the model
# misses in the cleaned logs; results/discrepancy/findings.json, model_patch.yaml and figures.
# margin: held-out gain in noise variances per sample needed to name an effect, calibrated on
# effect-free rig logs (benchmarks/bench_discrepancy.py --calibrate; docs/discrepancy.md).
discrepancy:
  apply_patch: false     # true: downstream stages use results/discrepancy/model_patch.yaml (discrepancy.apply_patch)
  margin: 0.05
  ambiguity: 0.25        # a runner-up within 25 % of the winner's gain is reported as ambiguous
  n_blocks: 5            # blocked cross-validation: contiguous blocks per log
  evaluation_in_report: false  # true: the report also runs and shows the evaluation matrix (rule discrepancy_evaluation, ~2 min)
  consistency: 0.05      # reject a candidate that (earlier effects refitted) makes a signal worse by > 0.05 noise variances per sample
  # rule discrepancy_calibration (results/discrepancy/calibration.json): effect-free rig logs (the
  # evaluation's log design, seeds apart from its own effect-free seeds 101-108) set
  # margin >= margin_factor x their largest held-out gain, the structured-residual thresholds
  # >= threshold_factor x their largest excess, and the floor above which gaps are measured
  calibration:
    seeds: [1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009, 1010, 1011, 1012]
    margin_factor: 2.0
    threshold_factor: 1.25

# The ingest stage (rule ingest, docs/ingest.md): raw test logs -> results/logs/<id>.parquet,
# <id>.quality.json and results/figures/<id>_quality.png. The logs are those listed in
# <raw_dir>/manifest.yaml (format_version 1); without a manifest there is nothing to ingest.
ingest:
  raw_dir: data/raw              # holds manifest.yaml and the CSV/MF4 files it lists
  vehicles_dir: config/vehicles  # the manifest's `vehicle: NAME` is <vehicles_dir>/NAME.yaml
  grid_hz: 10                    # rate of the uniform output grid, from the first sample
  max_gap_s: 1.0                 # gaps up to this are interpolated; longer ones start a new segment
  gap_factor: 1.5                # an interval > gap_factor x the median interval counts as a gap
  unit_tolerance: 0.25           # unit checks accept ratios within 1 +- this (e.g. speed vs wheel speed)
  max_listed: 100                # gaps and conflicting duplicates listed one by one (all are counted)

# Validation against the logs and transmission parameter estimation (docs/validation.md;
# thesis 3.3 and 4.1-4.2). Log ids are those of <ingest.raw_dir>/manifest.yaml.
validation:
  battery_logs: all                            # 'all' or a list of log ids (rule validate_battery)
  torque_converter_logs: [tv-track-01, tv-track-02]   # rule validate_torque_converter
estimation:
  fit_logs: [tv-track-01]       # the test-track drive with open-clutch accelerations, as in the thesis (3.3.2)
  validate_logs: [tv-track-02]  # a drive on another day: the estimate is scored there too
  vehicle_log: tv-track-01      # whose manifest vehicle (config/vehicles/<name>.yaml) is estimated
  methods: [ga, slsqp, hybrid]  # the Table 4.1 comparison (hybrid = small GA, then SLSQP)
  bounds:                       # (3.4)-(3.6), motor-shaft quantities
    inertia_kgm2: [0.05, 5.0]
    coulomb_friction_Nm: [0.0, 50.0]
    viscous_friction_Nms_per_rad: [0.0, 0.3]
  ga: {pop_size: 50, n_gen: 100, seed: 20220601, crossover_prob: 0.9, crossover_eta: 15.0, mutation_eta: 20.0}
  slsqp:
    # two starts near the low and the high ends of the bounds, like the thesis' 20/10 and
    # 500/300 (Table 4.1; its table and figure captions disagree on which pairs go together)
    starts:
      - {inertia_kgm2: 0.2, coulomb_friction_Nm: 2.0, viscous_friction_Nms_per_rad: 0.005}
      - {inertia_kgm2: 4.0, coulomb_friction_Nm: 40.0, viscous_friction_Nms_per_rad: 0.2}
    maxiter: 100
    ftol: 1.0e-12
    step: 1.0e-4                # finite-difference step in bound-normalised coordinates
  hybrid_ga: {pop_size: 20, n_gen: 8, seed: 20220601, crossover_prob: 0.9, crossover_eta: 15.0, mutation_eta: 20.0}
  substeps: 10                  # integration substeps per 100 ms sample (10 ms Heun steps)
  integrator: heun              # heun (second order, trapezoid sample means) or euler (left sums; the discrepancy's)
  matched_start: true           # each open interval starts where its simulated first-sample mean is the measured one
  closing_samples: 2            # the last 2 samples of every open interval are not compared (clutch closing inside them)
  min_interval_samples: 5       # shorter open-clutch intervals are not used
  map_points: 31                # objective map resolution per axis
  jackknife_groups: 8           # model error: delete-one-group jackknife over 8 groups of open-clutch intervals
  model_error: max_lof_cluster  # the reported 95 % interval: the larger of lack-of-fit inflation and the interval sandwich (docs/validation.md; measured by rule estimation_coverage)
  coverage_in_report: false     # true: rule all also runs estimation_coverage (~4 min); the HTML report does not show it yet
  coverage:                     # rule estimation_coverage: cases of known truth (docs/validation.md)
    seeds: 10                   # cases per rig
    seed: 20261218              # seeds every truth draw and every log's noise
    rigs: [own, variant]
    scenario: shipped           # the own rig: this scenario's log own_log with the drawn truth
    own_log: tv-track-01
    ranges:                     # true values drawn uniformly (nominal 0.8 / 8.0 / 0.05; shipped truth 1.35 / 11.5 / 0.035)
      inertia_kgm2: [0.9, 1.6]
      coulomb_friction_Nm: [6.0, 14.0]
      viscous_friction_Nms_per_rad: [0.025, 0.07]

# Design studies (workflow/rules/design.smk, docs/design.md): the boomer's powertrain designed
# from the test vehicle's parameters [T 3.4-3.9, 4.4, 4.5]. [T x] = thesis, [A] = assumption of
# this study. Results: results/boomer/, results/sensitivity/, results/sizing/,
# results/configurations/, results/gear/ (JSON keys in docs/design.md).
design:
  seed: 20261212                # seeds every random choice (Sobol samples, robustness draws, GA, NSGA-II)
  source_vehicle: test_vehicle  # a key of vehicles: the vehicle whose parameters are carried over [T 3.4.1]
  vehicle: boomer               # a key of vehicles: the design target [T 3.4]
  cycle: boomer_ramp            # a key of cycles: the duty cycle [T 3.4, Figure 3.4]
  # where the test vehicle's transmission (inertia, coulomb and viscous friction) comes from:
  # `config` = the source vehicle file; `estimation` = results/estimation/transmission.json
  transmission_source: estimation   # results/estimation/transmission.json (the config's test_vehicle values when there are no logs)
  scaling:                      # [T 3.4.1] friction carried over, inertia scaled with C (3.1)
    transmission_inertia: scale_with_C   # or `carry` (take the test vehicle's value unchanged)
  sensitivity:                  # [T 2.8, 3.8, 4.4] on the scaled boomer, central configuration
    local:
      thesis_step: 0.5          # +50 % steps of [T Table 4.2]
      small_step: 0.001         # relative step of the derivative (2.37)
      # thesis_old/thesis_new/thesis_Sp: [T Table 4.2]. Its 0.5 -> 0.75 for the drag area and the
      # wheel inertia are not in our units (thesis_absolute: false): our base value +50 % instead.
      parameters:
        mass: {thesis_old: 12000, thesis_new: 18000, thesis_Sp: 0.9}
        rolling_resistance: {thesis_old: 0.03, thesis_new: 0.045, thesis_Sp: 0.17}
        drag_area: {thesis_old: 0.5, thesis_new: 0.75, thesis_Sp: 0.0, thesis_absolute: false}
        wheel_inertia: {thesis_old: 0.5, thesis_new: 0.75, thesis_Sp: 0.0, thesis_absolute: false}
        gear_ratio: {}          # beyond the thesis: gearbox ratio, auxiliary power, motor size
        aux_power: {}
        motor_size: {}
    global:                     # Sobol indices (SALib); ranges [A]
      base_samples: 256         # N (power of 2): N (D + 2) = 2560 simulations, one batched call
      resample_Hz: 1            # cycle rate for this study (the 10 Hz cycle agrees within 0.01 %)
      num_resamples: 200        # bootstrap resamples of the confidence intervals
      conf_level: 0.95
      ranges:                   # [low, high] absolute, or {relative: [low, high]} x the base value
        mass: [11000, 14000]
        rolling_resistance: [0.02, 0.04]
        drag_area: {relative: [0.5, 1.5]}
        wheel_inertia: {relative: [0.5, 1.5]}
        gear_ratio: [2.5, 4.5]
        aux_power: [3000, 9000]
        motor_size: {relative: [0.8, 1.3]}
        coulomb_friction: [4.0, 12.0]
  battery:                      # [T 3.4.2, 3.5.1]
    soc_max_pct: 95             # [T 3.4.2] usable window 95 % ...
    soc_min_pct: 20             # [T 3.4.2] ... to 20 % SOC
    margin_kWh: 10              # [T 3.4.2] about 10 kWh added for losses and cooling
    installed_pack_mass_kg: 620 # [A] mass of the pack inside the boomer file's mass_kg (65 kWh at 9.5 kg/kWh)
    max_extra_subpacks: 4       # a pack failing a check grows by up to this many subpacks
    subpacks:                   # [A] catalogue: LFP subpacks connected in parallel (values are assumptions)
      - {name: LFP-13, nominal_energy_kWh: 13.1, nominal_voltage_V: 655, cells_in_series: 200, cells_in_parallel: 1,
         cell_capacity_Ah: 20, mass_kg: 140, cell_min_voltage_V: 2.5, cell_max_voltage_V: 3.65, max_discharge_C: 3, max_charge_C: 1}
      - {name: LFP-20, nominal_energy_kWh: 19.6, nominal_voltage_V: 655, cells_in_series: 200, cells_in_parallel: 1,
         cell_capacity_Ah: 30, mass_kg: 200, cell_min_voltage_V: 2.5, cell_max_voltage_V: 3.65, max_discharge_C: 3, max_charge_C: 1}
      - {name: LFP-33, nominal_energy_kWh: 32.7, nominal_voltage_V: 655, cells_in_series: 200, cells_in_parallel: 1,
         cell_capacity_Ah: 50, mass_kg: 310, cell_min_voltage_V: 2.5, cell_max_voltage_V: 3.65, max_discharge_C: 3, max_charge_C: 1}
  requirements:                 # motor requirements (2.20)-(2.24) and gear bounds (2.29)
    start_grade_pct: 20         # [A] start on the steepest ramp (the duty's 14 % [T 3.4] plus margin)
    max_grade_pct: 20           # [A] alpha_max of (2.29)
    stiction_coefficient: 1.2   # [A] C_stat of (2.21)
    motor_efficiency: 0.90      # [A] eta_motor of (2.21)
    payload_kg: 0               # [A] m_v,loaded - m_v: a drill rig carries no payload
    acceleration: {v_req_kmh: 12, t_req_s: 8, v_base_kmh: null}  # [A] (2.22); null: from the motor's base-speed fraction
    torque_margin: 0.1          # [A] sized motor = max(requirement, duty demand) x (1 + margin)
    power_margin: 0.1           # [A]
    speed_margin: 0.1           # [A] on (2.20)
    torque_density_Nm_per_kg: 20   # [A] lightest motor per N m of peak torque (direct-drive hub motors)
    motor_scaling:              # losses of a scaled motor by its main dimensions, torque ~ D^2 L (docs/design.md)
      variable: diameter        # length | diameter | both; diameter: how low-speed high-torque machines are built
    power_density_kW_per_kg: {}    # [A] per configuration; missing = the reference motor's (0.46 kW/kg)
    planetary: {ring_teeth: 84, sun_teeth: 16, efficiency: 0.97}  # [A] hub_planetary: ratio 6.25
  configurations:               # [T 2.7, 3.6, 3.7]
    list: [central, axle, hub, hub_planetary]
    cycles: [boomer_ramp, slope_route]   # keys of cycles; the first is the duty of the ranking study
    catalogue:                  # [A] motor classes compared beside the scaled reference motor (config/motors/)
      central: config/motors/pmsm_high_speed.yaml
      axle: config/motors/pmsm_high_speed.yaml
      hub: config/motors/hub_direct_drive.yaml
      hub_planetary: config/motors/pmsm_high_speed.yaml
    robustness:                 # [A] ranges of the uncertain parameters (Latin hypercube)
      samples: 400
      resample_Hz: 1
      motor_loss_factor: {central: [0.8, 1.25], axle: [0.8, 1.25], hub: [0.8, 1.25], hub_planetary: [0.8, 1.25]}
      motor_scaling_variables: [length, diameter, both]   # the scaling law drawn per sample (equally likely)
      motor_mass_factor: [0.8, 1.3]
      component_masses_kg: {gearbox: [350, 550], torque_converter: [140, 220], differential: [450, 750], planetary: [80, 160]}
      efficiencies: {gearbox: [0.95, 0.97], differential: [0.93, 0.97], planetary: [0.95, 0.985]}
  gear:                         # [T 3.9, 4.5]: objective (3.7), constraints (3.8)-(3.16)
    configurations: [central, hub_planetary]   # axle and hub have no ratio to choose (reported as such)
    alpha_energy: 0.5           # [A] weights of (3.7); each term is divided by its value at the start
    alpha_efficiency: 0.5       # [A]
    resample_Hz: 2              # cycle rate for the search (null: as given)
    slsqp: {rel_step: 1.0e-4, ftol: 1.0e-10, max_iter: 50}
    sweep: {points: 61, extend: 0.1}        # ratio grid over the bounds, extended by 10 % each side
    ga: {pop_size: 16, n_gen: 12, agreement: 0.02}   # GA cross-check; agrees within 2 % of the ratio
    pareto: {resample_Hz: 1, ratio_range: [1.5, 5.0], motor_factor_range: [0.5, 2.0], pop_size: 40, n_gen: 30}

# Speed-trajectory optimisation by deterministic dynamic programming (rule ddp, docs/ddp.md)
# [T 2.10.3, 3.10, 4.6]: results/ddp/<case>/trajectory.csv, summary.json and figures. The stage
# is distance (grid.ds_m), the state the speed (grid.n_speeds points) and, with gear_ratios, the
# gear (2-DOF). Cost: battery energy + alpha_v * int 1/(3.6 v) dt + alpha_a * int (v - v_opt)^2 dt
# [T 3.10.3] (J, v in m/s; both weights 0 except in boomer_penalised), and with max_trip_time_s a
# Lagrange multiplier on the trip time (bisection). Every case starts and ends at standstill.
ddp:
  grid:                         # every case; a case may override ds_m and n_speeds
    ds_m: 1.0                   # distance step of the stages (m); within 0.03 % of the converged energy (2 m: 0.15 %)
    n_speeds: 400               # speed grid from 0 to the highest allowed speed
  cases:                        # the name is the {case} wildcard (results/ddp/<case>/)
    boomer:                     # case 1 [T 4.6.1]
      vehicle: boomer           # a key of vehicles
      route: slope_route        # a key of cycles holding a route, or a route file (YAML or CSV)
      max_trip_time_s: 870      # the route's own reference drive (5 km/h cruise, 0.25 m/s^2 ramps) takes 869.7 s
    arbitrary_vehicle:          # case 2 [T 4.6.2]: heavier, larger frontal area, larger motor
      vehicle: arbitrary_vehicle
      route: slope_route
      max_trip_time_s: 870
    boomer_traction:            # case 1 as the thesis' Matlab model counts energy: motor side only,
      vehicle: boomer           # no auxiliary load [T 3.10.2]; here the trip-time limit binds
      route: slope_route
      max_trip_time_s: 870
      auxiliaries: false
    arbitrary_vehicle_traction: # case 2 likewise
      vehicle: arbitrary_vehicle
      route: slope_route
      max_trip_time_s: 870
      auxiliaries: false
    boomer_penalised:           # case 1 with the thesis' full objective (3.10.3): slow-driving and speed-deviation
      vehicle: boomer           # penalties beside the energy. The thesis gives no values (its figures are
      route: slope_route        # normalised): these are [A], sized so each penalty is worth about 1 kW at
      max_trip_time_s: 870      # 5 km/h from v_opt, against 6 kW of auxiliaries
      alpha_v: 5000             # [A] J m/s^2: alpha_v / (3.6 v) = 1 kW at 5 km/h
      alpha_a: 1000             # [A] J s/m^2: alpha_a (v - v_opt)^2 = 1 kW at 1 m/s from v_opt
      v_opt_kmh: 6              # [A] the speed the deviation penalty pulls towards
    test_vehicle_gears:         # 2-DOF, speed and gear [T 6.3.4]: the test vehicle's gearbox with three
      vehicle: test_vehicle     # ratios (they replace driveline.gearbox.ratio 3.5; differential 14 stays)
      route: slope_route
      max_trip_time_s: 870
      gear_ratios: [5.0, 3.5, 2.2]  # [A] first to third gear
      shift_penalty_J: 5000     # [A] cost of every shift, on top of the rotor energy it moves
      shift_efficiency: 0.9     # [A] the motor synchronises a shift: supplies / recovers the rotor energy

# A whole shift of the rig (rules shift, shift_sizing, shift_wind, shift_figures; docs/shift.md)
# [T 6.3.1 cooling system and drill, 6.3.3 DP for battery management, wind as a stochastic variable]:
# results/shift/. The SOC window is design.battery's; the pack catalogue of the sizing is
# design.battery.subpacks. [A] = assumption of this study, with its reason in docs/shift.md.
shift:
  vehicle: boomer                       # a key of vehicles
  shift: config/shifts/boomer_8h.yaml   # the shift description (schema src/rigenergy/io/schemas/shift.schema.yaml)
  step_s: 10                            # time step of drilling, charging and idle periods
  thermal:
    battery: {specific_heat_J_per_kgK: 1000, cell_mass_kg_per_kWh: 7.0, ua_coolant_W_per_K_per_kWh: 4.0,
              ua_air_W_per_K_per_kWh: 0.3, ua_air_per_mps: 0.5, coolant_C: 25, entropic_cell_V_per_K: 0.0,
              max_temperature_C: 45}    # [A] all; entropic 0: the vehicle file gives no dOCV/dT
    motor: {heat_capacity_J_per_K: 150000, ua_W_per_K: 60, ua_per_mps: 0.3, derate_start_C: 110, derate_zero_C: 150}  # [A]
    chiller: {carnot_fraction: 0.4, approach_K: 5, cop_max: 6, pump_W: 300, heater_efficiency: 1.0}          # [A]
    charge_derating: {low_zero_C: 0, low_full_C: 10, high_full_C: 40, high_zero_C: 50}                     # [A]
  ageing:
    # cycle term: Wang et al. 2011, J. Power Sources 196:3942, eq. (3) and Table 2 (A123 2.2 Ah LFP cells)
    b_c_rates: [0.5, 2, 6, 10]
    b_values: [31630, 21681, 12934, 15512]
    activation_J_per_mol: 31700
    c_rate_J_per_mol: 370.3
    exponent: 0.55
    reference_cell_Ah: 2.2
    # calendar term k sqrt(t), the form of LFP storage studies (e.g. Naumann et al. 2018, J. Energy
    # Storage 17:153); coefficients [A]: 3 % in the first year at 25 degC and 50 % SOC
    calendar_k_pct_per_sqrt_day: 0.16
    calendar_activation_J_per_mol: 40000
    calendar_soc_slope: 0.5
    end_of_life_fade_pct: 20            # 80 % capacity
    shifts_per_year: 700                # [A] two shifts a day, 350 days
  charging_dp:
    levels: [0.0, 0.25, 0.5, 0.75, 1.0] # charging power per connected period, fractions of the charger rating
    soc_step_pct: 0.5
    soc_margin_pct: 5                   # [A] reserve above soc_min on the legs that follow
    energy_price_EUR_per_kWh: 0.10      # [A]
    pack_cost_EUR_per_kWh: 400          # [A] replacement pack
  sizing:
    charger_ratings_kW: [10, 15, 25, 50]   # [A] candidates
    max_subpacks: 6                        # packs of 1..6 subpacks of each catalogue type
  wind:
    route: config/cycles/slope_route.yaml  # the route of the ddp cases
    ds_m: 5
    n_speeds: 120
    max_trip_time_s: 870
    states_mps: [-2.0, 0.0, 2.0]        # [A] ventilation air against the direction of travel
    transition: [[0.90, 0.08, 0.02], [0.05, 0.90, 0.05], [0.02, 0.08, 0.90]]   # [A] per segment
    initial: [0.25, 0.5, 0.25]          # [A]
    segment_m: 50                       # [A] the air may change every 50 m (doors, crosscuts, other machines)
    samples: 200
    seed: 20260318

# A parameter sweep for large studies on a cluster (rule `sweep`, profiles/slurm, README):
# vehicles x cycles x configurations x samples, each point an independent job. Not part of `all`.
sweep:
  vehicles: [boomer, arbitrary_vehicle]   # names in `vehicles`
  cycles: [boomer_ramp, slope_route]      # names in `cycles`
  configurations: [central, axle]         # driveline configurations (mass re-derived, docs/model.md)
  samples: 3                              # sample 0 is the nominal point; 1..samples-1 are drawn
  seed: 20261212                          # seeds every draw
  ranges:                                 # factors on the vehicle file's values, drawn uniformly
    mass_kg: [0.9, 1.1]
    rolling_resistance: [0.8, 1.2]
    aux_power_W: [0.7, 1.3]
