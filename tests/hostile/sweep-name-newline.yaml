# hostile (exit 2): a sweep name ending in a newline
# error: name:
name: 's

  '
base: ../../scenarios/scara-tdc-paper.yaml
axes:
- path: sensor.seed
  values:
  - 0
  - 1
