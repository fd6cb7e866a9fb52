# hostile (exit 2): a derived axis value that is not a number
name: s
base: ../../scenarios/scara-tdc-paper.yaml
axes:
- path: controller.pole_scale
  values:
  - abc
