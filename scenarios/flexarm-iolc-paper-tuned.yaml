# variant oracle, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.948129 at start, model_scale 0.7 (as shipped: 0.999962 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.948129 (+5.19e-02)  m=1: 0.930423 (+6.96e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.911870 (+8.81e-02)  m=1: 0.919432 (+8.06e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.917090 (+8.29e-02)  m=1: 0.910052 (+8.99e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.920135 (+7.99e-02)  m=1: 0.905293 (+9.47e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.921172 (+7.88e-02)  m=1: 0.902767 (+9.72e-02)
# variant tdo, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.115728 at start, model_scale 0.7 (as shipped: 1.179635 at target, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.115728 (-1.16e-01)  m=1: 1.115726 (-1.16e-01)
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.115728 (-1.16e-01)  m=1: 1.115726 (-1.16e-01)
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.115727 (-1.16e-01)  m=1: 1.115725 (-1.16e-01)
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.115725 (-1.16e-01)  m=1: 1.115724 (-1.16e-01)
#     target   y=[0.5, 1.071]  m=0.7: 1.115723 (-1.16e-01)  m=1: 1.115722 (-1.16e-01)
# variant tdo-ia, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 114.326, observer.pick = 0
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end)
#   worst spectral radius of the linearised loop 1.228265 at start, model_scale 0.7 (as shipped: 1.308000 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.228265 (-2.28e-01)  m=1: 1.025309 (-2.53e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.023411 (-2.34e-02)  m=1: 1.050097 (-5.01e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.994537 (+5.46e-03)  m=1: 0.990925 (+9.07e-03)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.991342 (+8.66e-03)  m=1: 0.986271 (+1.37e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.993217 (+6.78e-03)  m=1: 0.974128 (+2.59e-02)
# variant ekf, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 4641.59
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   worst spectral radius of the linearised loop 0.988912 at start, model_scale 0.7 (as shipped: 1.005261 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.988912 (+1.11e-02)  m=1: 0.977184 (+2.28e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.982845 (+1.72e-02)  m=1: 0.976166 (+2.38e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.982846 (+1.72e-02)  m=1: 0.976166 (+2.38e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.984290 (+1.57e-02)  m=1: 0.976166 (+2.38e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.988773 (+1.12e-02)  m=1: 0.976166 (+2.38e-02)
# variant kalman, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 1e-10
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.q = 1e-10 (lower end)
#   worst spectral radius of the linearised loop 1.056741 at start, model_scale 1 (as shipped: 1.459055 at path75%, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.056741 (-5.67e-02)  m=1: 1.056741 (-5.67e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.056740 (-5.67e-02)  m=1: 1.056740 (-5.67e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.056739 (-5.67e-02)  m=1: 1.056739 (-5.67e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.056736 (-5.67e-02)  m=1: 1.056736 (-5.67e-02)
#     target   y=[0.5, 1.071]  m=0.7: 1.056733 (-5.67e-02)  m=1: 1.056733 (-5.67e-02)
name: flexarm-iolc-paper-tuned
description: 'the flexarm-iolc-paper case, the ekf and kalman variants added, with gains found by `tdo-mj
  tune` over controller model scales 0.7 and 1 (docs/theory.md §13.3): IOLC, model scale 1.0; true states
  vs the paper''s TDO (gains as printed, K23 sign corrected) vs the input-aware TDO (docs/theory.md §9)
  vs numerical differentiation.'
plant: {model: ../assets/flexarm.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: paper
duration: 3.0
control: {rate: 1000}
reference:
  kind: step
  target: [0.5, 1.0708]
  model_poles: [-20, -20, -20, -20]
sensor:
  resolver:
    counts_per_rev: 4096
    gear: [1, 1]
    side: joint
  noise_std: [0, 0]
  seed: 0
controller:
  kind: iolc
  poles: [-160.0, -160.0, -160.0, -160.0]
  model_scale: 1.0
divergence: {max_abs_state: 10000.0}
variants:
- name: oracle
  observer: {kind: oracle}
- name: tdo
  observer:
    kind: tdo
    gains:
      poles:
      - [-5.0, -10.0, -20.0, -40.0, -80.0]
      - [-5.0, -10.0, -20.0, -40.0, -80.0]
      pick: 1
- name: tdo-ia
  observer:
    kind: tdo-ia
    gains:
      poles:
      - [-114.3262629818316, -228.6525259636632, -457.3050519273264, -914.6101038546528, -1829.2202077093057]
      - [-114.3262629818316, -228.6525259636632, -457.3050519273264, -914.6101038546528, -1829.2202077093057]
      pick: 0
- name: numdiff
  observer: {kind: numdiff}
- name: ekf
  observer: {kind: ekf, q: 4641.588833612767}
- name: kalman
  observer: {kind: kalman, q: 1.0e-10}
