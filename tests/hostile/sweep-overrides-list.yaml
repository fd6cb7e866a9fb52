# hostile (exit 2): overrides that are a list
# error: overrides:
name: s
base: ../../scenarios/scara-tdc-paper.yaml
overrides:
- 1
- 2
axes:
- path: sensor.seed
  values:
  - 0
  - 1
