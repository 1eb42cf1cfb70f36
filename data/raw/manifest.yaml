# Logs of the virtual test rig (synthetic; see README.md)
format_version: 1
logs:
- id: tv-battery-01
  file: tv-battery-01.csv
  vehicle: test_vehicle
  description: 'battery-focused drive: long climbs at 8 km/h, deep discharge from
    52 % SOC'
  ambient_temp_C: 12
- id: tv-track-01
  file: tv-track-01.csv
  vehicle: test_vehicle
  description: 'test-track drive: accelerations that open the lockup clutch, braking
    with regeneration'
  ambient_temp_C: 12
- id: tv-ramp-01
  file: tv-ramp-01.csv
  vehicle: test_vehicle
  description: climbs and descents up to 14 % with hill starts and regenerative braking
  ambient_temp_C: 13
- id: tv-track-02
  file: tv-track-02.csv
  vehicle: test_vehicle
  description: 'second day, cold morning: test-track accelerations and ramps for cross-validation'
  ambient_temp_C: 2
