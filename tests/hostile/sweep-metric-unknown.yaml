# hostile (exit 2): an unknown metric
# error: metric:
name: s
base: ../../scenarios/scara-tdc-paper.yaml
metric: tracking_rsm
axes:
- path: sensor.seed
  values:
  - 0
  - 1
