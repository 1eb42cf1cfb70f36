$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Study configuration of the rigenergy workflow (config/config.yaml). Snakemake's
  validate() checks it and fills the defaults given here.
type: object
additionalProperties: false
required: [vehicles, cycles, duty, simulate]

$defs:
  range:
    type: array
    description: "[low, high]"
    items: {type: number}
    minItems: 2
    maxItems: 2
  design_parameter:
    description: a parameter of rigenergy.study.design.sensitivity.PARAMETERS
    enum: [mass, drag_area, wheel_inertia, rolling_resistance, gear_ratio, aux_power, motor_size, motor_loss,
           coulomb_friction, viscous_friction, gearbox_efficiency]
  bound:
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
  ga:
    type: object
    additionalProperties: false
    properties:
      pop_size: {type: integer, minimum: 2}
      n_gen: {type: integer, minimum: 1}
      seed: {type: integer}
      crossover_prob: {type: number, minimum: 0, maximum: 1}
      crossover_eta: {type: number, exclusiveMinimum: 0}
      mutation_eta: {type: number, exclusiveMinimum: 0}
  name:
    type: string
    description: a run name, used in file names (no path separators or double underscores)
    pattern: "^[A-Za-z0-9][A-Za-z0-9_-]*$"
    not: {pattern: "__"}
  files:
    type: object
    minProperties: 1
    propertyNames: {$ref: "#/$defs/name"}
    additionalProperties: {type: string, minLength: 1}

properties:
  vehicles:
    $ref: "#/$defs/files"
    description: vehicle name -> vehicle parameter file (config/vehicles/*.yaml)
  cycles:
    $ref: "#/$defs/files"
    description: cycle name -> drive cycle file (YAML segments/route or CSV)
  duty:
    type: object
    description: the duty cycle whose energy breakdown leads the report
    additionalProperties: false
    default: {}
    properties:
      vehicle: {$ref: "#/$defs/name", default: boomer, description: a key of vehicles}
      cycle: {$ref: "#/$defs/name", default: boomer_ramp, description: a key of cycles}
  simulate:
    type: array
    description: simulation runs; each makes results/simulate/{vehicle}__{cycle}__{mode}.json/.parquet
    minItems: 1
    items:
      type: object
      additionalProperties: false
      required: [vehicle, cycle]
      properties:
        vehicle: {$ref: "#/$defs/name", description: a key of vehicles}
        cycle: {$ref: "#/$defs/name", description: a key of cycles}
        mode:
          enum: [qss, dynamic]
          default: qss
          description: qss = quasi-static (backward), dynamic = forward with driver controller
  report:
    type: object
    description: the HTML report reports/report.html
    additionalProperties: false
    default: {}
    properties:
      title:
        type: string
        minLength: 1
        default: "Battery-electric drill rigs: energy study"
        description: heading and <title> of the report
  discrepancy:
    # the block's schema is packaged with the library (the command line validates with it too)
    $ref: "discrepancy.schema.yaml"
    default: {}
  ingest:
    type: object
    description: the ingest stage (docs/ingest.md); the logs are those of <raw_dir>/manifest.yaml
    additionalProperties: false
    default: {}
    properties:
      raw_dir:
        type: string
        minLength: 1
        default: data/raw
        description: directory holding manifest.yaml and the log files it lists
      vehicles_dir:
        type: string
        minLength: 1
        default: config/vehicles
        description: directory of the vehicle files named by the manifest (<name>.yaml)
      grid_hz:
        type: number
        exclusiveMinimum: 0
        default: 10
        description: rate of the uniform output grid (Hz), starting at the first sample
      max_gap_s:
        type: number
        exclusiveMinimum: 0
        default: 1.0
        description: gaps up to this long (s) are interpolated; longer gaps split the log into segments
      gap_factor:
        type: number
        exclusiveMinimum: 1
        default: 1.5
        description: an interval longer than gap_factor x the median sampling interval counts as a gap
      unit_tolerance:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.25
        description: relative tolerance of the unit-plausibility ratios
      max_listed:
        type: integer
        minimum: 1
        default: 100
        description: at most this many gaps and conflicting duplicates are listed one by one
  validation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      battery_logs:
        oneOf: [{const: all}, {type: array, items: {type: string}}]
        default: all
      torque_converter_logs: {type: array, items: {type: string}, default: []}
  estimation:
    type: object
    additionalProperties: false
    required: [fit_logs, vehicle_log]
    properties:
      fit_logs: {type: array, items: {type: string}, minItems: 1}
      validate_logs: {type: array, items: {type: string}, default: []}
      vehicle_log: {type: string}
      methods:
        type: array
        items: {enum: [ga, slsqp, hybrid]}
        minItems: 1
        default: [ga, slsqp, hybrid]
      bounds:
        type: object
        additionalProperties: false
        properties:
          inertia_kgm2: {$ref: "#/$defs/bound"}
          coulomb_friction_Nm: {$ref: "#/$defs/bound"}
          viscous_friction_Nms_per_rad: {$ref: "#/$defs/bound"}
      ga: {$ref: "#/$defs/ga"}
      hybrid_ga: {$ref: "#/$defs/ga"}
      slsqp:
        type: object
        additionalProperties: false
        properties:
          starts:
            type: array
            minItems: 1
            items:
              type: object
              additionalProperties: false
              required: [inertia_kgm2, coulomb_friction_Nm, viscous_friction_Nms_per_rad]
              properties:
                inertia_kgm2: {type: number}
                coulomb_friction_Nm: {type: number}
                viscous_friction_Nms_per_rad: {type: number}
          maxiter: {type: integer, minimum: 1}
          ftol: {type: number, exclusiveMinimum: 0}
          step: {type: number, exclusiveMinimum: 0}
      substeps: {type: integer, minimum: 1, description: "integration substeps per 100 ms sample"}
      integrator: {enum: [euler, heun], default: heun, description: "pump-speed integrator: heun (trapezoid sample means) or euler (left sums)"}
      matched_start: {type: boolean, default: true, description: "each open interval starts where its simulated first-sample mean is the measured one"}
      closing_samples: {type: integer, minimum: 0, default: 2, description: "last samples of every open interval left out (the clutch closes inside them)"}
      min_interval_samples: {type: integer, minimum: 2}
      map_points: {type: integer, minimum: 3}
      jackknife_groups: {type: integer, minimum: 0, description: "groups of open-clutch intervals of the jackknife (model-error uncertainty)"}
      jackknife_refits: {type: boolean, default: false, description: "also the jackknife by SLSQP refits (uncertainty.jackknife; about 1 s)"}
      model_error:
        enum: [hessian, lack_of_fit, cluster, jackknife, max_lof_jackknife, max_lof_cluster]
        description: "the reported 95 % interval (docs/validation.md; measured by rule estimation_coverage)"
      coverage_in_report: {type: boolean, default: false, description: "run rule estimation_coverage (about 4 min) with the study targets (rule all and report); the report's estimation section then shows the coverage"}
      coverage:
        type: object
        additionalProperties: false
        description: "rule estimation_coverage: cases of known truth on the own and the variant rig"
        properties:
          seeds: {type: integer, minimum: 1, description: "cases per rig"}
          seed: {type: integer, minimum: 0, description: "seeds every truth draw and every log's noise"}
          rigs: {type: array, items: {enum: [own, variant]}, minItems: 1}
          scenario: {type: string, description: "the own rig's scenario (config/rig/scenarios.yaml)"}
          own_log: {type: string, description: "the own rig's log of that scenario"}
          ranges:
            type: object
            additionalProperties: false
            description: "true values drawn uniformly in [low, high]"
            properties:
              inertia_kgm2: {$ref: "#/$defs/bound"}
              coulomb_friction_Nm: {$ref: "#/$defs/bound"}
              viscous_friction_Nms_per_rad: {$ref: "#/$defs/bound"}

  design:
    type: object
    description: the design studies (workflow/rules/design.smk, docs/design.md)
    additionalProperties: false
    default: {}
    properties:
      seed: {type: integer, minimum: 0, default: 20261212, description: seeds every random choice of the design studies}
      source_vehicle: {$ref: "#/$defs/name", default: test_vehicle, description: a key of vehicles (parameters carried over)}
      vehicle: {$ref: "#/$defs/name", default: boomer, description: a key of vehicles (the design target)}
      cycle: {$ref: "#/$defs/name", default: boomer_ramp, description: a key of cycles (the duty cycle)}
      transmission_source:
        enum: [config, estimation]
        default: config
        description: "config: the source vehicle file's transmission; estimation: results/estimation/transmission.json"
      scaling:
        type: object
        additionalProperties: false
        default: {}
        properties:
          transmission_inertia: {enum: [scale_with_C, carry], default: scale_with_C}
      sensitivity:
        type: object
        additionalProperties: false
        default: {}
        properties:
          local:
            type: object
            additionalProperties: false
            default: {}
            properties:
              thesis_step: {type: number, exclusiveMinimum: 0, default: 0.5}
              small_step: {type: number, exclusiveMinimum: 0, maximum: 0.1, default: 0.001}
              parameters:
                type: object
                minProperties: 1
                default: {mass: {thesis_old: 12000, thesis_new: 18000, thesis_Sp: 0.9},
                          rolling_resistance: {thesis_old: 0.03, thesis_new: 0.045, thesis_Sp: 0.17}}
                propertyNames: {$ref: "#/$defs/design_parameter"}
                additionalProperties:
                  type: [object, "null"]
                  additionalProperties: false
                  properties:
                    thesis_old: {type: number, exclusiveMinimum: 0}
                    thesis_new: {type: number, exclusiveMinimum: 0}
                    thesis_Sp: {type: number}
                    thesis_absolute: {type: boolean}
          global:
            type: object
            additionalProperties: false
            default: {}
            properties:
              base_samples: {type: integer, minimum: 2, default: 256, description: "N, a power of 2"}
              resample_Hz: {type: [number, "null"], exclusiveMinimum: 0, default: 1}
              num_resamples: {type: integer, minimum: 10, default: 200}
              conf_level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
              ranges:
                type: object
                minProperties: 2
                default: {mass: [11000, 14000], rolling_resistance: [0.02, 0.04], aux_power: [3000, 9000]}
                propertyNames: {$ref: "#/$defs/design_parameter"}
                additionalProperties:
                  oneOf:
                    - {$ref: "#/$defs/range"}
                    - {type: object, additionalProperties: false, required: [relative], properties: {relative: {$ref: "#/$defs/range"}}}
      battery:
        type: object
        additionalProperties: false
        default: {}
        required: [subpacks]
        properties:
          soc_max_pct: {type: number, minimum: 0, maximum: 100, default: 95}
          soc_min_pct: {type: number, minimum: 0, maximum: 100, default: 20}
          margin_kWh: {type: number, minimum: 0, default: 10}
          installed_pack_mass_kg: {type: number, minimum: 0, default: 620}
          max_extra_subpacks: {type: integer, minimum: 0, default: 4}
          subpacks:
            type: array
            minItems: 1
            items:
              type: object
              additionalProperties: false
              required: [name, cells_in_series, cells_in_parallel, cell_capacity_Ah, mass_kg, cell_min_voltage_V,
                         cell_max_voltage_V, max_discharge_C, max_charge_C]
              properties:
                name: {$ref: "#/$defs/name"}
                nominal_energy_kWh: {type: number, exclusiveMinimum: 0, description: declared; the model's energy comes from the cells}
                nominal_voltage_V: {type: number, exclusiveMinimum: 0}
                cells_in_series: {type: integer, minimum: 1}
                cells_in_parallel: {type: integer, minimum: 1}
                cell_capacity_Ah: {type: number, exclusiveMinimum: 0}
                mass_kg: {type: number, exclusiveMinimum: 0}
                cell_min_voltage_V: {type: number, exclusiveMinimum: 0}
                cell_max_voltage_V: {type: number, exclusiveMinimum: 0}
                max_discharge_C: {type: number, exclusiveMinimum: 0}
                max_charge_C: {type: number, exclusiveMinimum: 0}
                resistance_factor: {type: number, exclusiveMinimum: 0, default: 1.0}
      requirements:
        type: object
        additionalProperties: false
        default: {}
        properties:
          start_grade_pct: {type: number, minimum: 0, default: 20}
          max_grade_pct: {type: number, exclusiveMinimum: 0, default: 20}
          stiction_coefficient: {type: number, minimum: 0, default: 1.2}
          motor_efficiency: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.9}
          payload_kg: {type: number, minimum: 0, default: 0}
          acceleration:
            type: object
            additionalProperties: false
            default: {}
            properties:
              v_req_kmh: {type: number, exclusiveMinimum: 0, default: 12}
              t_req_s: {type: number, exclusiveMinimum: 0, default: 8}
              v_base_kmh: {type: [number, "null"], minimum: 0, default: null}
          torque_margin: {type: number, minimum: 0, default: 0.1}
          power_margin: {type: number, minimum: 0, default: 0.1}
          speed_margin: {type: number, minimum: 0, default: 0.1}
          torque_density_Nm_per_kg: {type: [number, "null"], exclusiveMinimum: 0, default: 20}
          motor_scaling:
            type: object
            additionalProperties: false
            default: {}
            description: how a scaled motor's losses follow its size (docs/design.md, motor scaling law)
            properties:
              variable: {enum: [length, diameter, both], default: diameter, description: "torque ~ D^2 L reached through the active length, the diameter or both"}
          power_density_kW_per_kg:
            type: object
            default: {}
            additionalProperties: false
            properties:
              central: {type: number, exclusiveMinimum: 0}
              axle: {type: number, exclusiveMinimum: 0}
              hub: {type: number, exclusiveMinimum: 0}
              hub_planetary: {type: number, exclusiveMinimum: 0}
          planetary:
            type: object
            additionalProperties: false
            default: {ring_teeth: 84, sun_teeth: 16, efficiency: 0.97}
            required: [ring_teeth, sun_teeth, efficiency]
            properties:
              ring_teeth: {type: integer, minimum: 1}
              sun_teeth: {type: integer, minimum: 1}
              efficiency: {type: number, exclusiveMinimum: 0, maximum: 1}
      configurations:
        type: object
        additionalProperties: false
        default: {}
        properties:
          list:
            type: array
            minItems: 1
            uniqueItems: true
            items: {enum: [central, axle, hub, hub_planetary]}
            default: [central, axle, hub, hub_planetary]
          cycles:
            type: array
            minItems: 1
            items: {$ref: "#/$defs/name"}
            default: [boomer_ramp]
            description: keys of cycles; the first is the cycle of the ranking-robustness study
          catalogue:
            type: object
            default: {}
            additionalProperties: false
            description: configuration -> a motor-class file (config/motors/*.yaml) compared beside the scaled reference motor
            properties:
              central: {type: string, minLength: 1}
              axle: {type: string, minLength: 1}
              hub: {type: string, minLength: 1}
              hub_planetary: {type: string, minLength: 1}
          robustness:
            type: object
            additionalProperties: false
            default: {}
            properties:
              samples: {type: integer, minimum: 2, default: 400}
              resample_Hz: {type: [number, "null"], exclusiveMinimum: 0, default: 1}
              motor_loss_factor:
                type: object
                additionalProperties: {$ref: "#/$defs/range"}
                default: {central: [0.8, 1.25], axle: [0.8, 1.25], hub: [0.8, 1.25], hub_planetary: [0.8, 1.25]}
              motor_scaling_variables:
                type: array
                uniqueItems: true
                items: {enum: [length, diameter, both]}
                default: [length, diameter, both]
                description: the motor-scaling law is an uncertain input, one of these per sampled world (equally likely); empty = the configured law only
              motor_mass_factor: {$ref: "#/$defs/range", default: [0.8, 1.3]}
              component_masses_kg:
                type: object
                additionalProperties: {$ref: "#/$defs/range"}
                default: {gearbox: [350, 550], torque_converter: [140, 220], differential: [450, 750], planetary: [80, 160]}
              efficiencies:
                type: object
                additionalProperties: false
                properties:
                  gearbox: {$ref: "#/$defs/range"}
                  differential: {$ref: "#/$defs/range"}
                  planetary: {$ref: "#/$defs/range"}
                default: {gearbox: [0.95, 0.97], differential: [0.93, 0.97], planetary: [0.95, 0.985]}
      gear:
        type: object
        additionalProperties: false
        default: {}
        properties:
          configurations:
            type: array
            items: {enum: [central, axle, hub, hub_planetary]}
            default: [central, hub_planetary]
          alpha_energy: {type: number, minimum: 0, default: 0.5}
          alpha_efficiency: {type: number, minimum: 0, default: 0.5}
          resample_Hz: {type: [number, "null"], exclusiveMinimum: 0, default: 2}
          slsqp:
            type: object
            additionalProperties: false
            default: {}
            properties:
              rel_step: {type: number, exclusiveMinimum: 0, default: 1.0e-4}
              ftol: {type: number, exclusiveMinimum: 0, default: 1.0e-10}
              max_iter: {type: integer, minimum: 1, default: 50}
          sweep:
            type: object
            additionalProperties: false
            default: {}
            properties:
              points: {type: integer, minimum: 3, default: 61}
              extend: {type: number, minimum: 0, default: 0.1}
          ga:
            type: object
            additionalProperties: false
            default: {}
            properties:
              pop_size: {type: integer, minimum: 2, default: 16}
              n_gen: {type: integer, minimum: 1, default: 12}
              agreement: {type: number, exclusiveMinimum: 0, default: 0.02}
          pareto:
            type: object
            additionalProperties: false
            default: {}
            properties:
              resample_Hz: {type: [number, "null"], exclusiveMinimum: 0, default: 1}
              ratio_range: {$ref: "#/$defs/range", default: [1.5, 5.0]}
              motor_factor_range: {$ref: "#/$defs/range", default: [0.5, 2.0]}
              pop_size: {type: integer, minimum: 4, default: 40}
              n_gen: {type: integer, minimum: 1, default: 30}
  ddp:
    type: object
    description: speed-trajectory optimisation by deterministic dynamic programming (rule ddp, docs/ddp.md)
    additionalProperties: false
    default: {}
    properties:
      grid:
        type: object
        description: distance step and speed grid of every case
        additionalProperties: false
        default: {}
        properties:
          ds_m: {type: number, exclusiveMinimum: 0, default: 2.0, description: distance step of the stages (m)}
          n_speeds: {type: integer, minimum: 3, default: 400, description: speed grid points from 0 to the highest allowed speed}
      cases:
        type: object
        description: case name -> one optimisation; results/ddp/<case>/
        default: {}
        propertyNames: {$ref: "#/$defs/name"}
        additionalProperties:
          type: object
          additionalProperties: false
          required: [vehicle, route]
          description: >
            Options left out take the library's defaults (rigenergy.study.ddp.options.DDPOptions, docs/ddp.md).
          properties:
            vehicle: {$ref: "#/$defs/name", description: a key of vehicles}
            route: {type: string, minLength: 1, description: "a key of cycles holding a route, or a route YAML/CSV file"}
            ds_m: {type: number, exclusiveMinimum: 0, description: overrides grid.ds_m}
            n_speeds: {type: integer, minimum: 3, description: overrides grid.n_speeds}
            max_trip_time_s: {type: [number, "null"], exclusiveMinimum: 0, description: "longest trip time (s); null: no limit"}
            alpha_v: {type: number, minimum: 0, description: "weight of int 1/(3.6 v) dt (J m/s^2), default 0"}
            alpha_a: {type: number, minimum: 0, description: "weight of int (v - v_opt)^2 dt (J s/m^2), default 0"}
            v_opt_kmh: {type: [number, "null"], minimum: 0, description: v_opt of the deviation penalty (needed when alpha_a > 0)}
            v_start_kmh: {type: number, minimum: 0, description: "speed at the start, default 0 (standstill)"}
            v_end_kmh: {type: number, minimum: 0, description: "speed at the end, default 0 (standstill)"}
            max_speed_kmh: {type: [number, "null"], exclusiveMinimum: 0, description: cap of the speed grid besides the route and vehicle limits}
            auxiliaries: {type: boolean, description: "false: the auxiliary load is left out (traction energy only), default true"}
            gear_ratios:
              type: [array, "null"]
              items: {type: number, exclusiveMinimum: 0}
              minItems: 1
              description: 2-DOF gearbox ratios, first gear first (replace driveline.gearbox.ratio)
            shift_penalty_J: {type: number, minimum: 0, description: "2-DOF: cost of each gear change (J), default 0"}
            shift_efficiency: {type: number, exclusiveMinimum: 0, maximum: 1, description: "2-DOF: efficiency of the motor synchronising a shift, default 0.9"}
            soc_passes: {type: integer, minimum: 1, description: "passes of the SOC fixed point, default 2"}
            soc_block_pct: {type: number, exclusiveMinimum: 0, description: "largest SOC spread in one block of stages (%), default 1"}
            baseline_accel_mps2: {type: number, exclusiveMinimum: 0, description: "ramps of the constant-speed comparison, default 0.25"}
            backend: {enum: [auto, numpy, numba], description: "sweep implementation, default auto (numba)"}
  shift:
    type: object
    description: the shift stage (docs/shift.md); the settings are checked by rigenergy.study.shift.settings
    required: [vehicle, shift]
    properties:
      vehicle: {type: string}
      shift: {type: string}
      step_s: {type: number, exclusiveMinimum: 0}
      thermal: {type: object}
      ageing: {type: object}
      charging_dp: {type: object}
      sizing: {type: object}
      wind:
        type: object
        properties:
          route: {type: string, default: config/cycles/slope_route.yaml}
        default: {route: config/cycles/slope_route.yaml}
    additionalProperties: false
  trace:
    type: object
    description: >
      trace-miss policy of the simulate runs and the sweep (rigenergy.simulation.trace,
      docs/reliability.md): a drive the powertrain cannot follow is refused unless accept_miss.
      No defaults here: a missing key takes rigenergy.simulation.trace.TracePolicy's value
      (false, 2 km/h, 1 s, 0.02), so the config's digest is unchanged without the block.
    additionalProperties: false
    properties:
      accept_miss: {type: boolean, description: "true: accept the miss and report the shortfall (summary key trace_miss)"}
      speed_tolerance_kmh: {type: number, exclusiveMinimum: 0, description: "dynamic: largest tolerated |v - v_cycle|"}
      time_tolerance_s: {type: number, minimum: 0, description: longest tolerated run of missing intervals}
      torque_tolerance: {type: number, minimum: 0, description: "qss: tolerated relative excess of the torque demand over the envelope"}
  sweep:
    type: object
    additionalProperties: false
    required: [vehicles, cycles, configurations, samples, seed]
    properties:
      vehicles: {type: array, items: {type: string}, minItems: 1}
      cycles: {type: array, items: {type: string}, minItems: 1}
      configurations: {type: array, items: {enum: [central, axle, hub, hub_planetary]}, minItems: 1}
      samples: {type: integer, minimum: 1}
      seed: {type: integer}
      ranges:
        type: object
        additionalProperties: {$ref: "#/$defs/bound"}
        default: {}
