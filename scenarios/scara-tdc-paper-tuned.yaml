# variant oracle, by `python -m tdo_mj.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): the controller's poles (shared by every variant)
#   replaced by: controller.pole_scale = 8
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in controller.pole_scale = 8 (upper end)
#   worst spectral radius of the linearised loop 0.926264 at start, model_scale 0.7 (as shipped: 0.987849 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.926264 (+7.37e-02)  m=1: 0.921877 (+7.81e-02)
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.926139 (+7.39e-02)  m=1: 0.921750 (+7.83e-02)
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.925783 (+7.42e-02)  m=1: 0.921390 (+7.86e-02)
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.925187 (+7.48e-02)  m=1: 0.920786 (+7.92e-02)
#     target   y=[1.047, 1.047]  m=0.7: 0.924375 (+7.56e-02)  m=1: 0.919962 (+8.00e-02)
# variant tdo-ia, by `python -m tdo_mj.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 4, observer.pole_base = 114.326, observer.pick = 0
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in observer.pole_ratio = 4 (upper end)
#   worst spectral radius of the linearised loop 0.988024 at start, model_scale 0.7 (as shipped: 0.994717 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.988024 (+1.20e-02)  m=1: 0.982408 (+1.76e-02)
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.987893 (+1.21e-02)  m=1: 0.982210 (+1.78e-02)
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.987513 (+1.25e-02)  m=1: 0.981633 (+1.84e-02)
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.986847 (+1.32e-02)  m=1: 0.980618 (+1.94e-02)
#     target   y=[1.047, 1.047]  m=0.7: 0.985882 (+1.41e-02)  m=1: 0.979138 (+2.09e-02)
# variant tdo, by `python -m tdo_mj.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.pole_ratio = 3, observer.pole_base = 5, observer.pick = 1
#   (candidate #1 by radius: NOT verified (no candidate's simulations completed within the shipped tracking RMS))
#   at the edge of the searched range in observer.pole_base = 5 (lower end)
#   worst spectral radius of the linearised loop 1.110248 at start, model_scale 1 (as shipped: 1.174101 at start, model_scale 1)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 1.099939 (-9.99e-02)  m=1: 1.110248 (-1.10e-01)
#     path25%  y=[0.2671, 0.2671]  m=0.7: 1.099325 (-9.93e-02)  m=1: 1.109570 (-1.10e-01)
#     path50%  y=[0.5241, 0.5241]  m=0.7: 1.097708 (-9.77e-02)  m=1: 1.107785 (-1.08e-01)
#     path75%  y=[0.7868, 0.7868]  m=0.7: 1.095347 (-9.53e-02)  m=1: 1.105179 (-1.05e-01)
#     target   y=[1.047, 1.047]  m=0.7: 1.092684 (-9.27e-02)  m=1: 1.102241 (-1.02e-01)
# variant ekf, by `python -m tdo_mj.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   left as it was: no candidate beats its worst radius 0.921877 at start, model_scale 1
# variant eso-ia, by `python -m tdo_mj.reproduce.tuned scara-tdc-paper` (docs/theory.md §13): its observer (the tracking poles kept)
#   replaced by: observer.omega = 3000
#   (candidate #1 by radius, the first whose simulations completed with a tracking RMS within the shipped one's)
#   at the edge of the searched range in observer.omega = 3000 (upper end)
#   worst spectral radius of the linearised loop 0.960797 at start, model_scale 0.7 (as shipped: 0.976908 at start, model_scale 0.7)
#   radius ρ and margin 1 − ρ per pose and controller model_scale:
#     start    y=[0, 0]  m=0.7: 0.960797 (+3.92e-02)  m=1: 0.927782 (+7.22e-02)
#     path25%  y=[0.2671, 0.2671]  m=0.7: 0.960042 (+4.00e-02)  m=1: 0.927206 (+7.28e-02)
#     path50%  y=[0.5241, 0.5241]  m=0.7: 0.957859 (+4.21e-02)  m=1: 0.926796 (+7.32e-02)
#     path75%  y=[0.7868, 0.7868]  m=0.7: 0.953996 (+4.60e-02)  m=1: 0.926105 (+7.39e-02)
#     target   y=[1.047, 1.047]  m=0.7: 0.948359 (+5.16e-02)  m=1: 0.925155 (+7.48e-02)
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
