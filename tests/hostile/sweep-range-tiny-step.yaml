# hostile (exit 2): a range with step 1e-9
# error: sweep.axes[0].range (controller.model_scale):
name: s
base: ../../scenarios/scara-tdc-paper.yaml
axes:
- path: controller.model_scale
  range:
    start: 0.5
    stop: 1.5
    step: 1.0e-09
