# The thesis' typical boomer duty cycle [T 3.4, Figure 3.4]: 8 minutes at 5 km/h on a 14 % slope,
# then 1 minute at rest, repeated for 45 minutes (5 repetitions of 9 minutes).
# Acceleration ramps [A]: 0 -> 5 km/h at 0.25 m/s^2 (5.6 s) at the start of each 8-minute drive,
# and 5 -> 0 km/h at 0.25 m/s^2 at the start of each rest minute, so the rig moves for 8 minutes
# of each 9. A segment holds speed_kmh for duration_s; the change from the previous segment's
# speed is a linear ramp at accel_mps2 inside the segment.
name: boomer_ramp
description: "Boomer duty: 8 min at 5 km/h on 14 % uphill, 1 min rest, repeated for 45 min"
sample_rate_Hz: 10
repeat: 5
segments:
  - {speed_kmh: 5.0, duration_s: 480, grade_pct: 14.0, accel_mps2: 0.25}
  - {speed_kmh: 0.0, duration_s: 60, grade_pct: 14.0, accel_mps2: 0.25}
