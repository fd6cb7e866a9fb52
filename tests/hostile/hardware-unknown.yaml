# hostile (exit 2): a hardware profile that is not a name
# error: hardware:
name: scara-tdc-paper
description: TDC with velocity and acceleration from the TDO (paper form and input-aware)
  vs backward differences, under resolver quantisation.
plant:
  model: ../../assets/scara.xml
  backend: mujoco
  physics_dt: 0.0001
hardware: [motor]
initial_state: rest
duration: 0.05
control:
  rate: 1000
reference:
  kind: step
  target:
  - 1.0471976
  - 1.0471976
  model_poles:
  - -15
  - -15
sensor:
  resolver:
    counts_per_rev: 4096
    gear:
    - 100
    - 80
    side: motor
  noise_std:
  - 0
  - 0
  seed: 0
controller:
  kind: tdc
  poles:
  - -15
  - -15
  model_scale: 1.0
variants:
- name: oracle
  observer:
    kind: oracle
- name: tdo
  observer:
    kind: tdo
    gains:
      poles:
      - - -300
        - -30
        - -40
      - - -300
        - -30
        - -40
- name: tdo-ia
  observer:
    kind: tdo-ia
    gains:
      poles:
      - - -300
        - -30
        - -40
      - - -300
        - -30
        - -40
- name: numdiff
  observer:
    kind: numdiff
