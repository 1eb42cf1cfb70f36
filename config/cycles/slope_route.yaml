# A route with uphill, flat and downhill sections for the speed optimisation [T 4.6, Figure 4.25]
# (shape after the figure, lengths and grades [A]). A route is distance based; `simulate` drives
# it at cruise_speed_kmh with accel_mps2 ramps, starting and ending at rest.
name: slope_route
description: "Uphill 14 %, flat, downhill 14 %, flat: the speed-optimisation route"
sample_rate_Hz: 10
cruise_speed_kmh: 5.0
accel_mps2: 0.25
route:
  - {length_m: 400, grade_pct: 14.0, max_speed_kmh: 8.0}
  - {length_m: 200, grade_pct: 0.0, max_speed_kmh: 10.0}
  - {length_m: 400, grade_pct: -14.0, max_speed_kmh: 8.0}
  - {length_m: 200, grade_pct: 0.0, max_speed_kmh: 10.0}
