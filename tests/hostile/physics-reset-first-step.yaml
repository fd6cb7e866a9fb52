# hostile (exit 0): u(0) = 8e9 N m (below MuJoCo's 1e10) gives an acceleration beyond it in the very first physics step; MuJoCo resets to qpos0 (BADQACC): diverged at 0.001 s, not complete
name: physics-reset-first-step
description: the single flexible joint's IOLC on a reference with model poles −2e4 ×4 (u(0) = 8e9 N m).
plant: {model: ../../assets/flexjoint.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest
duration: 0.05
control: {rate: 1000}
reference: {kind: step, target: [2.0708], model_poles: [-20000, -20000, -20000, -20000]}
sensor: {resolver: {counts_per_rev: 4096, side: joint}, seed: 0}
controller: {kind: iolc, poles: [-20, -20, -20, -20], model_scale: 1.0}
variants:
  - {name: oracle, observer: {kind: oracle}}
