# hostile (exit 0): IOLC with its model scaled by 1e8 asks |u| ≈ 1e15 N m, which MuJoCo zeroes (BADCTRL): every variant diverged, not complete
name: physics-iolc-model-scale-1e8
description: the arm's IOLC case with a controller model 1e8 times the plant's.
plant: {model: ../../assets/flexarm.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: paper
duration: 0.2
control: {rate: 1000}
reference: {kind: step, target: [0.5, 1.0708], model_poles: [-20, -20, -20, -20]}
sensor: {resolver: {counts_per_rev: 4096, gear: [1, 1], side: joint}, noise_std: [0, 0], seed: 0}
controller: {kind: iolc, poles: [-20, -20, -20, -20], model_scale: 1.0e8}
variants:
  - {name: oracle, observer: {kind: oracle}}
  - {name: numdiff, observer: {kind: numdiff}}
