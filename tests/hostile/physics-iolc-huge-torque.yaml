# hostile (exit 0): IOLC on a reference with model poles −3000 ×4 asks |u| ≈ 2e12 N m at t = 0, which MuJoCo zeroes (BADCTRL): every variant diverged, not complete
name: physics-iolc-huge-torque
description: the arm's IOLC case with a reference model 150 times faster than the paper's.
plant: {model: ../../assets/flexarm.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: paper
duration: 0.2
control: {rate: 1000}
reference: {kind: step, target: [0.5, 1.0708], model_poles: [-3000, -3000, -3000, -3000]}
sensor: {resolver: {counts_per_rev: 4096, gear: [1, 1], side: joint}, noise_std: [0, 0], seed: 0}
controller: {kind: iolc, poles: [-20, -20, -20, -20], model_scale: 1.0}
variants:
  - {name: oracle, observer: {kind: oracle}}
  - {name: numdiff, observer: {kind: numdiff}}
