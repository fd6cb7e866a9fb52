# hostile (exit 2): a derived axis value that is not a number
# error: sweep.axes[0] (controller.pole_scale = 'abc'):
name: s
base: ../../scenarios/scara-tdc-paper.yaml
axes:
- path: controller.pole_scale
  values:
  - abc
