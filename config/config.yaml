# Study configuration of the rigenergy Snakemake workflow (validated against
# workflow/schemas/config.schema.yaml, which also fills the defaults). Paths are relative to the
# repository root, where `snakemake` is run.

# Vehicle parameter sets: name -> vehicle file (schema src/rigenergy/schemas/vehicle.schema.yaml).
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

# The HTML report (reports/report.html).
report:
  title: "Battery-electric drill rigs: energy study"   # heading and <title> of the report
