# variant oracle, by `python -m tdo_mj.apps.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.926264 at start, model_scale 0.7 (as shipped: 0.987849 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.926264 ±1.3e-11 stable  m=1: 0.921877 ±3.4e-12 stable
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.926139 ±2.2e-10 stable  m=1: 0.921750 ±1.0e-11 stable
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.925783 ±1.4e-11 stable  m=1: 0.921390 ±5.1e-12 stable
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.925187 ±3.7e-10 stable  m=1: 0.920786 ±1.6e-11 stable
#     target   y=[1.047, 1.047]  m=0.7: 0.924375 ±1.6e-11 stable  m=1: 0.919962 ±1.2e-11 stable
# variant tdo-ia, by `python -m tdo_mj.apps.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 4, observer.pole_base = 114.326, observer.pick = 0
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in observer.pole_ratio = 4 (upper end)
#   worst spectral radius of the linearised loop 0.988024 at start, model_scale 0.7 (as shipped: 0.994717 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.988024 ±7.5e-12 stable  m=1: 0.982408 ±1.2e-11 stable
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.987893 ±4.1e-09 stable  m=1: 0.982210 ±3.0e-09 stable
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.987513 ±1.5e-07 stable  m=1: 0.981633 ±2.4e-07 stable
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.986847 ±1.5e-07 stable  m=1: 0.980619 ±2.2e-07 stable
#     target   y=[1.047, 1.047]  m=0.7: 0.985880 ±2.9e-07 stable  m=1: 0.979137 ±4.1e-07 stable
# variant tdo, by `python -m tdo_mj.apps.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 3, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.110248 at start, model_scale 1 (as shipped: 1.174101 at start, model_scale 1)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 1.099939 ±1.1e-12 unstable  m=1: 1.110248 ±2.5e-12 unstable
#     path25%  y=[0.2671, 0.2671]  m=0.7: 1.099325 ±6.8e-10 unstable  m=1: 1.109570 ±8.3e-10 unstable
#     path50%  y=[0.5241, 0.5241]  m=0.7: 1.097708 ±7.0e-10 unstable  m=1: 1.107785 ±6.4e-10 unstable
#     path75%  y=[0.7868, 0.7868]  m=0.7: 1.095347 ±6.4e-10 unstable  m=1: 1.105179 ±7.7e-10 unstable
#     target   y=[1.047, 1.047]  m=0.7: 1.092684 ±1.2e-09 unstable  m=1: 1.102241 ±1.2e-09 unstable
# variant ekf, by `python -m tdo_mj.apps.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   left as it was: no candidate beats its worst radius 0.921877 at start, model_scale 1
# variant eso-ia, by `python -m tdo_mj.apps.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.omega = 3000
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in observer.omega = 3000 (upper end)
#   worst spectral radius of the linearised loop 0.960816 at start, model_scale 0.7 (as shipped: 0.976908 at start, model_scale 0.7)
#   radius ρ ± its uncertainty and the certified verdict (docs/theory.md §14) per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.960816 ±2.1e-11 stable  m=1: 0.927811 ±2.7e-11 stable
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.960063 ±6.1e-06 stable  m=1: 0.927210 ±7.6e-06 stable
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.957871 ±6.2e-06 stable  m=1: 0.926801 ±7.7e-06 stable
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.954015 ±6.2e-06 stable  m=1: 0.926109 ±7.9e-06 stable
#     target   y=[1.047, 1.047]  m=0.7: 0.948375 ±9.5e-06 stable  m=1: 0.925158 ±1.3e-05 stable
name: scara-tdc-paper-tuned
description: 'the scara-tdc-paper case, the ekf and eso-ia variants added, with gains found by `tdo-mj
  tune` over controller model scales 0.7 and 1 (docs/theory.md §13.3): TDC with velocity and acceleration
  from the TDO (paper form and input-aware) vs backward differences, under resolver quantisation.'
plant: {model: ../assets/scara.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest
duration: 2.0
control: {rate: 1000}
reference:
  kind: step
  target: [1.0471976, 1.0471976]
  model_poles: [-15, -15]
sensor:
  resolver:
    counts_per_rev: 4096
    gear: [100, 80]
    side: motor
  noise_std: [0, 0]
  seed: 0
controller:
  kind: tdc
  poles: [-120.0, -120.0]
  model_scale: 1.0
variants:
- name: oracle
  observer: {kind: oracle}
- name: tdo
  observer:
    kind: tdo
    gains:
      poles:
      - [-5.0, -15.0, -45.0]
      - [-5.0, -15.0, -45.0]
      pick: 1
- name: tdo-ia
  observer:
    kind: tdo-ia
    gains:
      poles:
      - [-114.3262629818316, -457.3050519273264, -1829.2202077093057]
      - [-114.3262629818316, -457.3050519273264, -1829.2202077093057]
      pick: 0
- name: numdiff
  observer: {kind: numdiff}
- name: ekf
  observer: {kind: ekf}
- name: eso-ia
  observer: {kind: eso-ia, omega: 3000.0}
