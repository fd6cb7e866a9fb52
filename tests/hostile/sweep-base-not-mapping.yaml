# hostile (exit 2): a base that is a list
# error: base:
name: s
base: list-top.yaml
axes:
- path: sensor.seed
  values:
  - 0
  - 1
