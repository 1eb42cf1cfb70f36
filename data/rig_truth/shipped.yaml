effects:
  auxiliary_load:
    kind: plant
    magnitude: 1500.0
    meaning: an unmodelled constant auxiliary consumer
    unit: W
  capacity_fade:
    kind: plant
    magnitude: 0.12
    meaning: 'cell capacity lost to ageing: Q = Q_nominal (1 - m)'
    unit: fraction
  resistance_growth:
    kind: plant
    magnitude: 0.35
    meaning: 'internal resistance above the table: R = R_table (1 + m)'
    unit: fraction
logs:
  tv-battery-01:
    battery_energy_kWh: 44.8601
    battery_temp_end_C: 25.799
    battery_temp_start_C: 24.0
    distance_m: 5173.87
    duration_s: 2700.0
    end_soc_pct: 11.3431
    lockup_open_s: 43.0
    start_soc_pct: 52.0
  tv-ramp-01:
    battery_energy_kWh: 12.3279
    battery_temp_end_C: 24.896
    battery_temp_start_C: 27.0
    distance_m: 2583.3
    duration_s: 1799.9999999999995
    end_soc_pct: 69.0084
    lockup_open_s: 87.4
    start_soc_pct: 80.0
  tv-track-01:
    battery_energy_kWh: 14.3934
    battery_temp_end_C: 23.726
    battery_temp_start_C: 26.0
    distance_m: 3366.15
    duration_s: 1799.9999999999995
    end_soc_pct: 75.2117
    lockup_open_s: 143.9
    start_soc_pct: 88.0
  tv-track-02:
    battery_energy_kWh: 9.7524
    battery_temp_end_C: 10.558
    battery_temp_start_C: 11.0
    distance_m: 2068.83
    duration_s: 1199.9999999999998
    end_soc_pct: 84.3599
    lockup_open_s: 48.4
    start_soc_pct: 93.0
note: 'Known only to the rig: the pipeline never reads this file; tests and benchmarks
  use it to score what the pipeline recovered.'
scenario: shipped
seed: 20260302
true_values:
  aux_power_W: 6500.0
  battery.cell.capacity_Ah: 88.0
  battery.resistance_scale: 1.35
  driveline.gearbox.idle_loss_W_per_radps: 2.0
  driveline.transmission.coulomb_friction_Nm: 11.5
  driveline.transmission.inertia_kgm2: 1.35
  driveline.transmission.viscous_friction_Nms: 0.035
truth_parameters:
  battery.thermal_capacity_J_per_K: 770000.0
  battery.thermal_resistance_K_per_W: 0.01
  controller.kickdown_accel_mps2: 0.45
  controller.kickdown_max_speed_kmh: 11.0
  driveline.transmission.coulomb_friction_Nm: 11.5
  driveline.transmission.inertia_kgm2: 1.35
  driveline.transmission.viscous_friction_Nms: 0.035
vehicle: test_vehicle
