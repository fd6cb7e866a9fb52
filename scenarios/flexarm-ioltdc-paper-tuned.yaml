# variant oracle, by `python -m tdo_mj.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.976227 at start, model_scale 0.7 (as shipped: 1.000854 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.976227 (+2.38e-02)  m=1: 0.962152 (+3.78e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.946072 (+5.39e-02)  m=1: 0.931907 (+6.81e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.926954 (+7.30e-02)  m=1: 0.920962 (+7.90e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.920717 (+7.93e-02)  m=1: 0.914515 (+8.55e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.917010 (+8.30e-02)  m=1: 0.910545 (+8.95e-02)
# variant tdo-ia, by `python -m tdo_mj.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.009656 at path50%, model_scale 1 (as shipped: 1.054007 at path25%, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.999997 (+3.22e-06)  m=1: 0.999993 (+6.57e-06)
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.000131 (-1.31e-04)  m=1: 1.000374 (-3.74e-04)
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.006000 (-6.00e-03)  m=1: 1.009656 (-9.66e-03)
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.000301 (-3.01e-04)  m=1: 1.003906 (-3.91e-03)
#     target   y=[0.5, 1.071]  m=0.7: 0.999825 (+1.75e-04)  m=1: 0.999910 (+9.05e-05)
# variant tdo, by `python -m tdo_mj.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.183792 at path25%, model_scale 0.7 (as shipped: 1.288525 at target, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.183768 (-1.84e-01)  m=1: 1.183768 (-1.84e-01)
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.183792 (-1.84e-01)  m=1: 1.183792 (-1.84e-01)
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.183789 (-1.84e-01)  m=1: 1.183789 (-1.84e-01)
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.183789 (-1.84e-01)  m=1: 1.183789 (-1.84e-01)
#     target   y=[0.5, 1.071]  m=0.7: 1.183787 (-1.84e-01)  m=1: 1.183787 (-1.84e-01)
# variant ekf, by `python -m tdo_mj.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 2154.43
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   worst spectral radius of the linearised loop 0.989160 at target, model_scale 0.7 (as shipped: 1.007654 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.982859 (+1.71e-02)  m=1: 0.976163 (+2.38e-02)
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.982858 (+1.71e-02)  m=1: 0.976166 (+2.38e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.982860 (+1.71e-02)  m=1: 0.978219 (+2.18e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.984773 (+1.52e-02)  m=1: 0.978037 (+2.20e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.989160 (+1.08e-02)  m=1: 0.978404 (+2.16e-02)
# variant eso-ia, by `python -m tdo_mj.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.omega = 1865.07
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   worst spectral radius of the linearised loop 1.001248 at start, model_scale 0.7 (as shipped: 1.009129 at start, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.001248 (-1.25e-03)  m=1: 0.992187 (+7.81e-03)
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.981117 (+1.89e-02)  m=1: 0.971428 (+2.86e-02)
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.968616 (+3.14e-02)  m=1: 0.943299 (+5.67e-02)
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.987312 (+1.27e-02)  m=1: 0.929760 (+7.02e-02)
#     target   y=[0.5, 1.071]  m=0.7: 0.998281 (+1.72e-03)  m=1: 0.924493 (+7.55e-02)
name: flexarm-ioltdc-paper-tuned
description: 'the flexarm-ioltdc-paper case, the ekf and eso-ia variants added, with gains found by `tdo-mj
  tune` over controller model scales 0.7 and 1 (docs/theory.md §13.3): IOLTDC, model scale 1.0; true states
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
  kind: ioltdc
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
      - [-5.0, -10.0, -20.0, -40.0, -80.0]
      - [-5.0, -10.0, -20.0, -40.0, -80.0]
      pick: 1
- name: numdiff
  observer: {kind: numdiff}
- name: ekf
  observer: {kind: ekf, q: 2154.434690031878}
- name: eso-ia
  observer: {kind: eso-ia, omega: 1865.0671959500858}
