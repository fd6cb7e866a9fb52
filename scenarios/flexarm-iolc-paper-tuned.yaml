# variant oracle, by `python -m tdo_mj.apps.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.948129 at start, model_scale 0.7 (as shipped: 0.999962 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.948129 ±7.2e-11 stable  m=1: 0.930423 ±8.5e-11 stable
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.911870 ±1.1e-10 stable  m=1: 0.919432 ±2.4e-11 stable
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.917090 ±1.8e-11 stable  m=1: 0.910052 ±5.4e-11 stable
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.920135 ±1.0e-11 stable  m=1: 0.905293 ±4.3e-11 stable
#     target   y=[0.5, 1.071]  m=0.7: 0.921172 ±9.3e-12 stable  m=1: 0.902767 ±3.1e-11 stable
# variant tdo, by `python -m tdo_mj.apps.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.115728 at start, model_scale 0.7 (as shipped: 1.179635 at target, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.115728 ±2.8e-09 unstable  m=1: 1.115726 ±2.9e-09 unstable
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.115728 ±4.2e-09 unstable  m=1: 1.115726 ±7.9e-09 unstable
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.115727 ±3.0e-09 unstable  m=1: 1.115725 ±1.5e-09 unstable
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.115725 ±8.6e-10 unstable  m=1: 1.115724 ±6.5e-10 unstable
#     target   y=[0.5, 1.071]  m=0.7: 1.115724 ±6.9e-10 unstable  m=1: 1.115722 ±6.5e-10 unstable
# variant tdo-ia, by `python -m tdo_mj.apps.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 114.326, observer.pick = 0
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end)
#   worst spectral radius of the linearised loop 1.228265 at start, model_scale 0.7 (as shipped: 1.308000 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.228265 ±4.7e+01 undecided  m=1: 1.025309 ±4.7e+01 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.023455 ±1.5e-01 unstable  m=1: 1.050430 ±3.6e-01 undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.994359 ±4.0e-01 undecided  m=1: 0.990641 ±7.1e-01 undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.991066 ±5.7e-01 undecided  m=1: 0.985864 ±5.4e-01 undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.987787 ±1.2e+00 undecided  m=1: 0.981651 ±1.3e+00 undecided
# variant ekf, by `python -m tdo_mj.apps.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 4641.59
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   worst spectral radius of the linearised loop 0.989526 at target, model_scale 0.7 (as shipped: 1.005261 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.982844 ±6.2e-01 undecided  m=1: 0.976165 ±1.7e+00 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.982845 ±1.4e-04 stable  m=1: 0.976166 ±3.1e-01 undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.982846 ±5.1e-02 undecided  m=1: 0.976166 ±4.1e-01 undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.984649 ±4.0e-03 stable  m=1: 0.976166 ±2.6e-01 undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.989526 ±2.8e-04 stable  m=1: 0.976166 ±9.8e-01 undecided
# variant kalman, by `python -m tdo_mj.apps.reproduce.tuned flexarm-iolc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 1e-10
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.q = 1e-10 (lower end)
#   worst spectral radius of the linearised loop 1.056741 at start, model_scale 1 (as shipped: 1.459055 at path75%, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.056741 ±8.2e-10 unstable  m=1: 1.056741 ±8.0e-10 unstable
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.056740 ±7.6e-10 unstable  m=1: 1.056740 ±7.7e-10 unstable
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.056739 ±7.1e-10 unstable  m=1: 1.056739 ±7.3e-10 unstable
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.056736 ±6.8e-10 unstable  m=1: 1.056736 ±7.1e-10 unstable
#     target   y=[0.5, 1.071]  m=0.7: 1.056733 ±6.1e-10 unstable  m=1: 1.056733 ±6.5e-10 unstable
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
