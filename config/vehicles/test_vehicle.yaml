# The available test vehicle of the thesis (Boomer series, central PMSM, torque converter with
# lockup clutch, gearbox, differential). Legend: [T x.y] = thesis section/table/equation,
# [A] = assumption of this study (no public value; chosen to be plausible for the class and
# documented in docs/model.md). The virtual test rig that makes data/raw/ uses this file as its
# nominal design; its "true" hidden values live in the rig scenario, not here.
name: test_vehicle
description: "Available test vehicle, 18-21 t depending on configuration [T 1.1]"
mass_kg: 19500                # [T 1.1] 18 000-21 000 kg; mid-range value [A]
frontal_area_m2: 7.5          # [A] about 2.5 m wide x 3.0 m high
drag_coefficient: 0.9         # [A] box-shaped body
rolling_resistance: 0.03      # [T Table 4.2] baseline rolling resistance 0.03
air_density_kgm3: 1.2         # [A] underground air, about 20 degC
wheel_radius_m: 0.60          # [A] 12.00R24-class mining tyre
wheel_mass_kg: 400            # [A] tyre and rim, per wheel
wheel_inertia_constant: 0.7   # [A] C in (2.27); 0.5 is a solid disc, 1.0 a thin ring
n_wheels: 4
aux_power_W: 5000             # [A] cooling pumps, lights, cabin, controls while tramming
max_speed_kmh: 13
driveline:
  configuration: central      # [T 3.2.1]
  gearbox:                    # [T 2.6.3] efficiency 95-97 % for cog-wheel gearboxes
    ratio: 3.5                # [A]
    efficiency: 0.96
    idle_loss_W_per_radps: 2.0      # [A] (2.30) P0 = a*w + b*w^2 at the input shaft
    idle_loss_W_per_radps2: 0.004
  differential:
    ratio: 14.0               # [A] differential with hub reduction; total ratio 49
    efficiency: 0.95          # [A]
  transmission:               # nominal values until the estimation stage replaces them [A]
    inertia_kgm2: 0.8
    coulomb_friction_Nm: 8.0
    viscous_friction_Nms: 0.05
  torque_converter:           # [T 2.6.4, 3.2.8] characteristic shaped like a data-sheet curve [A]
    pump_diameter_m: 0.32
    fluid_density_kgm3: 870
    speed_ratio:     [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0]
    torque_ratio:    [2.3, 2.15, 2.0, 1.85, 1.7, 1.55, 1.4, 1.25, 1.1, 1.02, 1.0, 1.0, 1.0]
    capacity_factor: [0.00833, 0.00830, 0.00825, 0.00820, 0.00810, 0.00800, 0.00780, 0.00740,
                      0.00660, 0.00580, 0.00450, 0.00250, 0.0]
    lockup:
      engage_speed_kmh: 4.0   # [A] clutch closes above this speed
      disengage_speed_kmh: 2.5
  component_masses_kg:        # [A] used to re-derive the mass for other configurations [T 3.2.2]
    motor: 320
    gearbox: 450
    torque_converter: 180
    differential: 600
    planetary: 120
motor:                        # PMSM [T 2.4.1], values [A]
  max_torque_Nm: 800
  max_power_W: 160000
  max_speed_rpm: 3000
  continuous_torque_Nm: 450
  continuous_power_W: 90000
  rotor_inertia_kgm2: 0.35
  mass_kg: 320
  loss_model:                 # P_loss = kc*T^2 + ki*w + kw*w^3 + C0; about 96 % at 400 N*m, 1900 rpm
    copper_W_per_Nm2: 0.010
    iron_W_per_radps: 5.0
    windage_W_per_radps3: 2.0e-5
    constant_W: 300
inverter:
  efficiency: 0.97            # constant [T 2.5]
dcdc:
  efficiency: 0.95            # constant [T 2.5]; feeds aux_power_W
battery:                      # LFP pack from cells [A]; Epiroc's battery rigs use LFP chemistry
  chemistry: LFP
  cells_in_series: 192
  cells_in_parallel: 2
  initial_soc_pct: 95         # [T 3.4.2] upper end of the usable window
  temperature_C: 27           # [T Table 3.1] battery kept at 26-29 degC
  cell:
    capacity_Ah: 100
    min_voltage_V: 2.5
    max_voltage_V: 3.65
    max_discharge_current_A: 300   # 3C
    max_charge_current_A: 100      # 1C
    mass_kg: 2.0
  bms_limits:                 # the BMS's current derating [A]: LFP cells are charged only above 0 degC and at
    # reduced rates in the cold (typical LFP data sheets: charge 0-55 degC, discharge -20-60 degC);
    # the factors multiply the cell limits above; full rates from 8 degC and between 5 and 98 % SOC
    # (above 98 % the controller does not regenerate anyway: controller.regen_soc_max_pct)
    temperature_C:        [-10, 0, 5, 8]
    charge_factor:        [0.0, 0.15, 0.5, 1.0]
    discharge_factor:     [0.6, 1.0, 1.0, 1.0]
    soc_pct:              [0, 5, 98, 100]
    charge_soc_factor:    [1.0, 1.0, 1.0, 0.2]
    discharge_soc_factor: [0.3, 1.0, 1.0, 1.0]
  ocv:                        # typical LFP cell curve: flat plateau 3.25-3.34 V [A]
    soc_pct:        [0, 2, 5, 10, 15, 20, 30, 40, 50, 60, 70, 80, 90, 95, 98, 100]
    cell_voltage_V: [2.50, 2.90, 3.10, 3.20, 3.23, 3.25, 3.27, 3.28, 3.29, 3.30, 3.31, 3.33, 3.34, 3.36, 3.40, 3.55]
  resistance:                 # rises below 30 % SOC [T 2.3.3] and in the cold [T 2.3.2] [A]
    soc_pct:       [0, 10, 20, 30, 50, 80, 100]
    temperature_C: [-20, 0, 10, 25, 40]
    cell_resistance_mOhm:
      - [6.0, 4.2, 3.3, 3.0, 2.9, 2.9, 3.0]
      - [3.0, 2.1, 1.7, 1.5, 1.45, 1.45, 1.5]
      - [2.0, 1.4, 1.15, 1.0, 0.97, 0.97, 1.0]
      - [1.6, 1.1, 0.9, 0.8, 0.78, 0.78, 0.8]
      - [1.4, 0.98, 0.8, 0.7, 0.68, 0.68, 0.7]
controller:
  driver_kp_N_per_mps: 60000
  driver_ki_N_per_m: 20000
  driver_feedforward: true
  regen_soc_max_pct: 98
  brake_max_decel_mps2: 3.0
simulation:
  dynamic_dt_s: 0.01
