# hostile (exit 2): an override of the wrong type
# error: base with its overrides:
name: s
base: ../../scenarios/scara-tdc-paper.yaml
overrides:
  duration: long
axes:
- path: sensor.seed
  values:
  - 0
  - 1
