$schema: "https://json-schema.org/draft/2020-12/schema"
title: rigenergy vehicle parameter file
description: >
  One vehicle: body, wheels, driveline, motor, power electronics, battery and controllers.
  Every key carries its unit in its name. See docs/model.md for the meaning of each block.
type: object
additionalProperties: false
required: [name, mass_kg, frontal_area_m2, drag_coefficient, rolling_resistance, air_density_kgm3,
           wheel_radius_m, wheel_mass_kg, wheel_inertia_constant, aux_power_W, driveline, motor,
           inverter, battery]
$defs:
  pos: {type: number, exclusiveMinimum: 0}
  nonneg: {type: number, minimum: 0}
  eff: {type: number, exclusiveMinimum: 0, maximum: 1}
  numlist: {type: array, items: {type: number}, minItems: 2}
  gear:
    type: object
    additionalProperties: false
    required: [ratio, efficiency]
    properties:
      ratio: {$ref: "#/$defs/pos"}
      efficiency: {$ref: "#/$defs/eff"}
      idle_loss_W_per_radps: {$ref: "#/$defs/nonneg", default: 0}
      idle_loss_W_per_radps2: {$ref: "#/$defs/nonneg", default: 0}
properties:
  name: {type: string, minLength: 1}
  description: {type: string}
  mass_kg: {$ref: "#/$defs/pos", description: "total vehicle mass as configured in this file"}
  frontal_area_m2: {$ref: "#/$defs/pos"}
  drag_coefficient: {$ref: "#/$defs/nonneg"}
  rolling_resistance: {$ref: "#/$defs/nonneg"}
  air_density_kgm3: {$ref: "#/$defs/pos"}
  gravity_mps2: {$ref: "#/$defs/pos", default: 9.80665}
  wheel_radius_m: {$ref: "#/$defs/pos"}
  wheel_mass_kg: {$ref: "#/$defs/pos", description: "per wheel"}
  wheel_inertia_constant: {$ref: "#/$defs/pos", description: "C in J = C m r^2 (2.27)"}
  n_wheels: {type: integer, minimum: 2, default: 4}
  aux_power_W: {$ref: "#/$defs/nonneg"}
  max_speed_kmh: {$ref: "#/$defs/pos", default: 15}
  driveline:
    type: object
    additionalProperties: false
    required: [configuration]
    properties:
      configuration: {enum: [central, axle, hub, hub_planetary]}
      gearbox: {$ref: "#/$defs/gear"}
      differential: {$ref: "#/$defs/gear"}
      planetary:
        type: object
        additionalProperties: false
        required: [ring_teeth, sun_teeth, efficiency]
        properties:
          ring_teeth: {type: integer, minimum: 1}
          sun_teeth: {type: integer, minimum: 1}
          efficiency: {$ref: "#/$defs/eff"}
      torque_split:
        type: array
        items: {$ref: "#/$defs/nonneg"}
        description: "share of the total torque per motor; equal shares when absent"
      transmission:
        type: object
        additionalProperties: false
        required: [inertia_kgm2, coulomb_friction_Nm, viscous_friction_Nms]
        properties:
          inertia_kgm2: {$ref: "#/$defs/nonneg", description: "motor-side transmission inertia (impeller, gearbox input)"}
          coulomb_friction_Nm: {$ref: "#/$defs/nonneg"}
          viscous_friction_Nms: {$ref: "#/$defs/nonneg", description: "N*m per rad/s at the motor shaft"}
      torque_converter:
        type: object
        additionalProperties: false
        required: [pump_diameter_m, fluid_density_kgm3, speed_ratio, torque_ratio, capacity_factor, lockup]
        properties:
          pump_diameter_m: {$ref: "#/$defs/pos"}
          fluid_density_kgm3: {$ref: "#/$defs/pos"}
          speed_ratio: {$ref: "#/$defs/numlist"}
          torque_ratio: {$ref: "#/$defs/numlist"}
          capacity_factor: {$ref: "#/$defs/numlist"}
          lockup:
            type: object
            additionalProperties: false
            required: [engage_speed_kmh, disengage_speed_kmh]
            properties:
              engage_speed_kmh: {$ref: "#/$defs/nonneg"}
              disengage_speed_kmh: {$ref: "#/$defs/nonneg"}
      component_masses_kg:
        type: object
        additionalProperties: false
        description: "masses used to re-derive the vehicle mass for another configuration"
        properties:
          motor: {$ref: "#/$defs/nonneg"}
          gearbox: {$ref: "#/$defs/nonneg"}
          torque_converter: {$ref: "#/$defs/nonneg"}
          differential: {$ref: "#/$defs/nonneg"}
          planetary: {$ref: "#/$defs/nonneg"}
  motor:
    type: object
    additionalProperties: false
    required: [max_torque_Nm, max_power_W, max_speed_rpm]
    properties:
      type: {enum: [pmsm], default: pmsm}
      max_torque_Nm: {$ref: "#/$defs/pos", description: "peak, per motor"}
      max_power_W: {$ref: "#/$defs/pos", description: "peak, per motor"}
      max_speed_rpm: {$ref: "#/$defs/pos"}
      continuous_torque_Nm: {$ref: "#/$defs/pos"}
      continuous_power_W: {$ref: "#/$defs/pos"}
      rotor_inertia_kgm2: {$ref: "#/$defs/nonneg", default: 0}
      mass_kg: {$ref: "#/$defs/nonneg"}
      loss_model:
        type: object
        additionalProperties: false
        required: [copper_W_per_Nm2, iron_W_per_radps, windage_W_per_radps3, constant_W]
        properties:
          copper_W_per_Nm2: {$ref: "#/$defs/nonneg"}
          iron_W_per_radps: {$ref: "#/$defs/nonneg"}
          windage_W_per_radps3: {$ref: "#/$defs/nonneg"}
          constant_W: {$ref: "#/$defs/nonneg"}
      efficiency_map_file:
        type: string
        description: "CSV table (speed_rpm, torque_Nm, efficiency), relative to this file; replaces loss_model"
    anyOf:
      - required: [loss_model]
      - required: [efficiency_map_file]
  inverter:
    type: object
    additionalProperties: false
    required: [efficiency]
    properties:
      efficiency: {$ref: "#/$defs/eff"}
  dcdc:
    type: object
    additionalProperties: false
    required: [efficiency]
    default: {efficiency: 1.0}
    description: "the DC-DC converter of the auxiliaries; without it, an ideal one"
    properties:
      efficiency: {$ref: "#/$defs/eff"}
  battery:
    type: object
    additionalProperties: false
    required: [chemistry, cells_in_series, cells_in_parallel, cell, ocv, resistance, initial_soc_pct, temperature_C]
    properties:
      chemistry: {type: string}
      cells_in_series: {type: integer, minimum: 1}
      cells_in_parallel: {type: integer, minimum: 1}
      initial_soc_pct: {type: number, minimum: 0, maximum: 100}
      temperature_C: {type: number, minimum: -40, maximum: 80}
      cell:
        type: object
        additionalProperties: false
        required: [capacity_Ah, min_voltage_V, max_voltage_V, max_discharge_current_A, max_charge_current_A]
        properties:
          capacity_Ah: {$ref: "#/$defs/pos"}
          min_voltage_V: {$ref: "#/$defs/pos"}
          max_voltage_V: {$ref: "#/$defs/pos"}
          max_discharge_current_A: {$ref: "#/$defs/pos"}
          max_charge_current_A: {$ref: "#/$defs/pos"}
          mass_kg: {$ref: "#/$defs/pos"}
      ocv:
        type: object
        additionalProperties: false
        required: [soc_pct, cell_voltage_V]
        properties:
          soc_pct: {$ref: "#/$defs/numlist"}
          cell_voltage_V: {$ref: "#/$defs/numlist"}
      bms_limits:
        type: object
        additionalProperties: false
        description: >-
          the BMS's current limits: the cell's max_charge_current_A / max_discharge_current_A times a
          factor over the pack temperature (charge_factor, discharge_factor at temperature_C) and a
          factor over SOC (charge_soc_factor, discharge_soc_factor at soc_pct), interpolated, held at
          the table's ends; absent = the cell limits at every temperature and SOC
        required: [temperature_C, charge_factor, discharge_factor]
        properties:
          temperature_C: {$ref: "#/$defs/numlist"}
          charge_factor: {$ref: "#/$defs/numlist"}
          discharge_factor: {$ref: "#/$defs/numlist"}
          soc_pct: {$ref: "#/$defs/numlist"}
          charge_soc_factor: {$ref: "#/$defs/numlist"}
          discharge_soc_factor: {$ref: "#/$defs/numlist"}
      rc_pair:
        type: object
        additionalProperties: false
        description: "one RC polarisation pair: R1 = r1_fraction * R0(SOC, T), time constant tau_s"
        required: [r1_fraction, tau_s]
        properties:
          r1_fraction: {$ref: "#/$defs/nonneg"}
          tau_s: {$ref: "#/$defs/pos"}
      hysteresis:
        type: object
        additionalProperties: false
        description: "one-state OCV hysteresis: OCV + half_width * h, dh/dt = rate * |I| / 3600 * (-sign(I) - h)"
        required: [half_width_cell_V, rate_per_Ah]
        properties:
          half_width_cell_V: {$ref: "#/$defs/nonneg"}
          rate_per_Ah: {$ref: "#/$defs/pos"}
      low_soc_resistance:
        type: object
        additionalProperties: false
        description: "R0 times 1 + gain * ((knee - SOC) / knee)^2 below the knee, beyond the table"
        required: [gain, knee_soc_pct]
        properties:
          gain: {$ref: "#/$defs/nonneg"}
          knee_soc_pct: {$ref: "#/$defs/pos"}
      temperature_resistance:
        type: object
        additionalProperties: false
        description: "R0 times 1 + coeff_per_K * (reference_C - T) below the reference, beyond the table"
        required: [coeff_per_K, reference_C]
        properties:
          coeff_per_K: {$ref: "#/$defs/nonneg"}
          reference_C: {type: number}
      thermal:
        type: object
        additionalProperties: false
        description: "lumped pack temperature: C dT/dt = losses - (T - T_ambient) / R_th (dynamic mode)"
        required: [heat_capacity_J_per_K, thermal_resistance_K_per_W]
        properties:
          heat_capacity_J_per_K: {$ref: "#/$defs/pos"}
          thermal_resistance_K_per_W: {$ref: "#/$defs/pos"}
          ambient_C: {type: number, default: 20}
      resistance:
        type: object
        additionalProperties: false
        required: [soc_pct, temperature_C, cell_resistance_mOhm]
        properties:
          soc_pct: {$ref: "#/$defs/numlist"}
          temperature_C: {$ref: "#/$defs/numlist"}
          cell_resistance_mOhm:
            type: array
            description: "rows: temperatures, columns: SOC points"
            items: {$ref: "#/$defs/numlist"}
  controller:
    type: object
    additionalProperties: false
    default: {}
    properties:
      driver_kp_N_per_mps: {$ref: "#/$defs/nonneg", default: 60000}
      driver_ki_N_per_m: {$ref: "#/$defs/nonneg", default: 20000}
      driver_feedforward: {type: boolean, default: true}
      regen_soc_max_pct: {type: number, minimum: 0, maximum: 100, default: 98}
      brake_max_decel_mps2: {$ref: "#/$defs/pos", default: 3.0}
      kickdown_accel_mps2:
        $ref: "#/$defs/nonneg"
        default: 0
        description: "open the lockup clutch when the reference acceleration exceeds this (0 = never)"
      kickdown_max_speed_kmh: {$ref: "#/$defs/nonneg", default: 0}
  simulation:
    type: object
    additionalProperties: false
    default: {}
    properties:
      dynamic_dt_s: {$ref: "#/$defs/pos", default: 0.01}
