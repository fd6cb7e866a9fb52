# variant oracle, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.948129 at start, model_scale 0.7 (as shipped: 0.999962 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.948129 ±3.8e-11 stable  m=1: 0.930423 ±5.2e-11 stable
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.911870 ±2.3e-10 stable  m=1: 0.919432 ±7.0e-11 stable
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.917090 ±1.8e-11 stable  m=1: 0.910052 ±3.6e-11 stable
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.920135 ±2.0e-11 stable  m=1: 0.905293 ±7.2e-11 stable
#     target   y=[0.5, 1.071]  m=0.7: 0.921172 ±1.4e-11 stable  m=1: 0.902767 ±3.5e-11 stable
# variant tdo, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.115728 at start, model_scale 0.7 (as shipped: 1.179635 at target, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.115728 ±9.8e-03 undecided  m=1: 1.115726 ±9.7e-03 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.115728 ±inf undecided  m=1: 1.115726 ±inf undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.115727 ±inf undecided  m=1: 1.115725 ±inf undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.115725 ±3.4e-02 undecided  m=1: 1.115724 ±inf undecided
#     target   y=[0.5, 1.071]  m=0.7: 1.115724 ±inf undecided  m=1: 1.115722 ±inf undecided
# variant tdo-ia, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 114.326, observer.pick = 0
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end)
#   worst spectral radius of the linearised loop 1.228265 at start, model_scale 0.7 (as shipped: 1.308000 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.228265 ±4.7e-05 undecided  m=1: 1.025309 ±4.3e-04 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.023505 ±1.5e-01 undecided  m=1: 1.050609 ±4.0e-01 undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.994335 ±3.6e-02 undecided  m=1: 0.990602 ±4.5e-02 undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.991032 ±5.6e-01 undecided  m=1: 0.985813 ±5.5e-01 undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.987729 ±1.2e-02 undecided  m=1: 0.981570 ±2.6e-02 undecided
# variant ekf, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 4641.59
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   worst spectral radius of the linearised loop 0.989526 at target, model_scale 0.7 (as shipped: 1.005261 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.982844 ±inf undecided  m=1: 0.976166 ±inf undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.982845 ±inf undecided  m=1: 0.976166 ±inf undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.982846 ±inf undecided  m=1: 0.976166 ±inf undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.984649 ±inf undecided  m=1: 0.976166 ±inf undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.989526 ±inf undecided  m=1: 0.976166 ±inf undecided
# variant kalman, by `python -m tdo_mj.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 1e-10
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.q = 1e-10 (lower end)
#   worst spectral radius of the linearised loop 1.056741 at start, model_scale 1 (as shipped: 1.459055 at path75%, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.056741 ±inf undecided  m=1: 1.056741 ±inf undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.056740 ±inf undecided  m=1: 1.056740 ±inf undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.056739 ±inf undecided  m=1: 1.056739 ±inf undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.056736 ±inf undecided  m=1: 1.056736 ±inf undecided
#     target   y=[0.5, 1.071]  m=0.7: 1.056733 ±inf undecided  m=1: 1.056733 ±inf undecided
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
