# hostile (exit 2): a base without plant
# error: base:
name: s
base: sweep-base-no-plant-base.yaml
axes:
- path: sensor.seed
  values:
  - 0
  - 1
