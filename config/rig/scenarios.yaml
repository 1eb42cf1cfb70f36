# Scenarios of the virtual test rig (`rigenergy make-logs --scenario NAME --seed N --out DIR`).
# The rig is a higher-fidelity "truth" simulation of the test vehicle: the study model's
# components plus physics the study model does not assume (a lumped battery thermal model,
# hidden effects from the vocabulary in docs/rig.md, kick-down opening of the lockup clutch),
# true transmission parameters known only to the rig, a BMS whose SOC drifts from coulomb
# counting, and sensors with noise, quantisation, time jitter, dropped rows, gaps and empty cells.
# Keys under `truth` are dotted vehicle parameter names (see rigenergy.params) set in the rig only.
format_version: 1
scenarios:
  shipped:
    description: >
      The logs shipped in data/raw/: the test vehicle with an aged battery (capacity fade and
      resistance growth, like the thesis' physical machine, section 4.1.2) and an unmodelled
      auxiliary load, on two days.
    vehicle: test_vehicle
    truth:
      driveline.transmission.inertia_kgm2: 1.35        # true values; the config's nominal is 0.8
      driveline.transmission.coulomb_friction_Nm: 11.5  # nominal 8.0
      driveline.transmission.viscous_friction_Nms: 0.035  # nominal 0.05
      battery.thermal_capacity_J_per_K: 770000.0      # 384 cells x 2 kg x 1000 J/(kg K)
      battery.thermal_resistance_K_per_W: 0.01        # to the coolant / ambient
      controller.kickdown_accel_mps2: 0.45            # hard accelerations open the lockup clutch
      controller.kickdown_max_speed_kmh: 11.0
    effects:
      capacity_fade: 0.12          # 12 % of the capacity lost
      resistance_growth: 0.35      # R_int 35 % above the table
      auxiliary_load: 1500.0       # W drawn beyond aux_power_W (hydraulic cooling fan)
    sensors: {}
    logs:
      - id: tv-battery-01
        description: "battery-focused drive: long climbs at 8 km/h, deep discharge from 52 % SOC"
        day: 1
        start_time: "2026-03-02T08:10:00"
        ambient_temp_C: 12
        battery_temp_C: 24
        start_soc_pct: 52
        gaps: [[1210.0, 3.5]]
        cycle:
          repeat: 6
          segments:
            - {speed_kmh: 8.0, duration_s: 300, grade_pct: 14.0, accel_mps2: 0.3}
            - {speed_kmh: 6.0, duration_s: 120, grade_pct: -14.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 30, grade_pct: 0.0, accel_mps2: 0.4}
      - id: tv-track-01
        description: "test-track drive: accelerations that open the lockup clutch, braking with regeneration"
        day: 1
        start_time: "2026-03-02T10:30:00"
        ambient_temp_C: 12
        battery_temp_C: 26
        start_soc_pct: 88
        gaps: [[415.0, 2.0], [1102.0, 25.0]]
        cycle:
          repeat: 6
          segments:
            - {speed_kmh: 10.0, duration_s: 45, grade_pct: 0.0, accel_mps2: 0.6}
            - {speed_kmh: 5.0, duration_s: 25, grade_pct: 0.0, accel_mps2: 0.5}
            - {speed_kmh: 12.0, duration_s: 40, grade_pct: 0.0, accel_mps2: 0.55}
            - {speed_kmh: 0.0, duration_s: 30, grade_pct: 0.0, accel_mps2: 0.8}
            - {speed_kmh: 9.0, duration_s: 40, grade_pct: 5.0, accel_mps2: 0.5}
            - {speed_kmh: 3.0, duration_s: 20, grade_pct: 5.0, accel_mps2: 0.4}
            - {speed_kmh: 11.0, duration_s: 50, grade_pct: 0.0, accel_mps2: 0.6}
            - {speed_kmh: 0.0, duration_s: 50, grade_pct: 0.0, accel_mps2: 0.7}
      - id: tv-ramp-01
        description: "climbs and descents up to 14 % with hill starts and regenerative braking"
        day: 1
        start_time: "2026-03-02T13:00:00"
        ambient_temp_C: 13
        battery_temp_C: 27
        start_soc_pct: 80
        gaps: [[640.0, 1.5]]
        cycle:
          repeat: 5
          segments:
            - {speed_kmh: 6.0, duration_s: 60, grade_pct: 6.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 15, grade_pct: 10.0, accel_mps2: 0.4}
            - {speed_kmh: 5.0, duration_s: 70, grade_pct: 10.0, accel_mps2: 0.3}
            - {speed_kmh: 5.0, duration_s: 60, grade_pct: 14.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 20, grade_pct: 14.0, accel_mps2: 0.4}
            - {speed_kmh: 7.0, duration_s: 55, grade_pct: -14.0, accel_mps2: 0.3}
            - {speed_kmh: 8.0, duration_s: 60, grade_pct: -8.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 20, grade_pct: 0.0, accel_mps2: 0.5}
      - id: tv-track-02
        description: "second day, cold morning: test-track accelerations and ramps for cross-validation"
        day: 2
        start_time: "2026-03-09T07:40:00"
        ambient_temp_C: 2
        battery_temp_C: 11
        start_soc_pct: 93
        gaps: [[530.0, 2.5]]
        cycle:
          repeat: 4
          segments:
            - {speed_kmh: 10.0, duration_s: 45, grade_pct: 0.0, accel_mps2: 0.6}
            - {speed_kmh: 4.0, duration_s: 20, grade_pct: 0.0, accel_mps2: 0.5}
            - {speed_kmh: 11.0, duration_s: 40, grade_pct: 3.0, accel_mps2: 0.55}
            - {speed_kmh: 6.0, duration_s: 80, grade_pct: 12.0, accel_mps2: 0.4}
            - {speed_kmh: 7.0, duration_s: 60, grade_pct: -12.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 55, grade_pct: 0.0, accel_mps2: 0.7}
  effect_free:
    description: >
      The same vehicle and nominal design with no hidden effect and nominal transmission values:
      logs for calibrating the discrepancy workflow's false-alarm margin (not shipped).
    vehicle: test_vehicle
    truth:
      battery.thermal_capacity_J_per_K: 770000.0
      battery.thermal_resistance_K_per_W: 0.01
      controller.kickdown_accel_mps2: 0.45
      controller.kickdown_max_speed_kmh: 9.0
    effects: {}
    sensors: {}
    logs:
      - id: ef-track-01
        description: "test-track drive without hidden effects"
        day: 1
        start_time: "2026-03-02T10:30:00"
        ambient_temp_C: 12
        battery_temp_C: 26
        start_soc_pct: 85
        gaps: []
        cycle:
          repeat: 3
          segments:
            - {speed_kmh: 10.0, duration_s: 45, grade_pct: 0.0, accel_mps2: 0.6}
            - {speed_kmh: 5.0, duration_s: 25, grade_pct: 0.0, accel_mps2: 0.5}
            - {speed_kmh: 9.0, duration_s: 60, grade_pct: 10.0, accel_mps2: 0.4}
            - {speed_kmh: 6.0, duration_s: 60, grade_pct: -10.0, accel_mps2: 0.3}
            - {speed_kmh: 0.0, duration_s: 30, grade_pct: 0.0, accel_mps2: 0.7}
