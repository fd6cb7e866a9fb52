# variant oracle, by `python -m tdo_mj.apps.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.976227 at start, model_scale 0.7 (as shipped: 1.000854 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.976227 ±inf stable  m=1: 0.962152 ±inf stable
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.946082 ±inf stable  m=1: 0.931907 ±inf stable
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.926897 ±inf stable  m=1: 0.920962 ±inf stable
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.920677 ±inf stable  m=1: 0.914515 ±inf stable
#     target   y=[0.5, 1.071]  m=0.7: 0.916978 ±1.8e+01 stable  m=1: 0.910545 ±1.8e+02 stable
# variant tdo-ia, by `python -m tdo_mj.apps.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.009661 at path50%, model_scale 1 (as shipped: 1.054007 at path25%, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.999997 ±1.1e-10 stable  m=1: 0.999993 ±1.1e-10 stable
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.000130 ±inf no rest point  m=1: 1.000371 ±inf no rest point
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.005982 ±inf no rest point  m=1: 1.009661 ±1.6e-09 unstable
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.000301 ±1.5e-09 unstable  m=1: 1.003893 ±9.6e-10 unstable
#     target   y=[0.5, 1.071]  m=0.7: 0.999826 ±5.8e-08 stable  m=1: 0.999907 ±1.2e-09 stable
# variant tdo, by `python -m tdo_mj.apps.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 2, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_ratio = 2 (lower end), observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.183786 at start, model_scale 0.7 (as shipped: 1.288525 at target, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.183786 ±7.9e-09 unstable  m=1: 1.183786 ±8.2e-09 unstable
#     path25%  y=[0.1255, 1.445]  m=0.7: 1.183786 ±8.6e-09 unstable  m=1: 1.183786 ±8.6e-09 unstable
#     path50%  y=[0.2508, 1.32]  m=0.7: 1.183786 ±2.6e-09 unstable  m=1: 1.183786 ±2.9e-09 unstable
#     path75%  y=[0.3757, 1.195]  m=0.7: 1.183785 ±2.9e-09 unstable  m=1: 1.183785 ±2.8e-09 unstable
#     target   y=[0.5, 1.071]  m=0.7: 1.183783 ±2.8e-09 unstable  m=1: 1.183783 ±2.8e-09 unstable
# variant ekf, by `python -m tdo_mj.apps.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.q = 2154.43
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   worst spectral radius of the linearised loop 0.989780 at target, model_scale 0.7 (as shipped: 1.007654 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 0.982857 ±2.4e-01 undecided  m=1: 0.976165 ±1.4e+00 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.982858 ±9.1e-02 undecided  m=1: 0.976166 ±4.8e-02 undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.982859 ±3.0e-03 stable  m=1: 0.976166 ±1.4e-02 stable
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.984786 ±3.6e-03 stable  m=1: 0.976166 ±1.9e-01 undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.989780 ±4.5e-02 undecided  m=1: 0.976166 ±6.2e-01 undecided
# variant eso-ia, by `python -m tdo_mj.apps.reproduce.tuned flexarm-ioltdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.omega = 1865.07
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   worst spectral radius of the linearised loop 1.001263 at start, model_scale 0.7 (as shipped: 1.009129 at start, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 1.571]  m=0.7: 1.001263 ±5.0e-01 undecided  m=1: 0.992214 ±5.1e-01 undecided
#     path25%  y=[0.1255, 1.445]  m=0.7: 0.985139 ±3.0e-01 undecided  m=1: 0.970315 ±1.3e+02 undecided
#     path50%  y=[0.2508, 1.32]  m=0.7: 0.959211 ±2.2e+00 undecided  m=1: 0.943598 ±4.1e+02 undecided
#     path75%  y=[0.3757, 1.195]  m=0.7: 0.969813 ±5.8e+00 undecided  m=1: 0.929494 ±2.8e+02 undecided
#     target   y=[0.5, 1.071]  m=0.7: 0.980008 ±1.6e+01 undecided  m=1: 0.924720 ±3.8e+03 undecided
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
