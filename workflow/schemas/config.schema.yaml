$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Study configuration of the rigenergy workflow (config/config.yaml). Snakemake's
  validate() checks it and fills the defaults given here.
type: object
additionalProperties: false
required: [vehicles, cycles, duty, simulate]

$defs:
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
