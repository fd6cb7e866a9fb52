# hostile (exit 2): a 10^6-member grid
# error: axes:
name: s
base: ../../scenarios/scara-tdc-paper.yaml
axes:
- path: sensor.seed
  range:
    start: 0
    stop: 999
    num: 1000
- path: controller.model_scale
  range:
    start: 0.5
    stop: 1.5
    num: 1000
