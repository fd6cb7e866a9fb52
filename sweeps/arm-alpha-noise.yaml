# The paper's section 5 question for the arm: how α and the observer's gain scale trade
# robustness to modelling error against sensitivity to noise. IOLTDC (the Fig. 4 case)
# from rest, input-aware TDO (the paper's form destabilises the loop at every gain tried:
# docs/reproduction/REPORT.md), 1 s per member.
name: arm-alpha-noise
base: ../scenarios/flexarm-ioltdc-paper.yaml
overrides:
  duration: 1.0
  initial_state: rest
  sensor.resolver.counts_per_rev: 65536
variants: [tdo-ia]
mode: grid
axes:
  - {path: observer.alpha, values: [0.5, 0.7, 0.8, 0.9, 0.95]}
  - {path: observer.pole_scale, values: [1.0, 2.0, 4.0]}
  - {path: sensor.noise_std, values: [0.0, 1.0e-6, 1.0e-5, 1.0e-4]}
  - {path: controller.model_scale, values: [0.7, 1.0, 1.3]}
metric: tracking_rms
record: [best, worst]
heatmaps:
  - {x: observer.alpha, y: sensor.noise_std, metric: estimation_rms.z14}
  - {x: observer.alpha, y: controller.model_scale, metric: tracking_rms}
  - {x: observer.pole_scale, y: sensor.noise_std, metric: estimation_rms.z14}
