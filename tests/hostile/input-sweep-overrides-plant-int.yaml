# hostile (exit 2): an override that replaces the plant section by a number
# command: sweep
# error: base with its overrides:
name: s
base: valid.yaml
overrides:
  plant: 3
axes:
- path: sensor.seed
  values:
  - 0
  - 1
