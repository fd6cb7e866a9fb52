# The single-link flexible-joint arm (docs/theory.md §10; assets/README.md): the classic
# benchmark of the flexible-joint literature, SISO, relative degree 4, fastest mode
# sqrt(k/I + k/J) = 500 rad/s (ωL = 0.5 at 1 kHz) — as stiff, for the loop, as the arm.
name: flexjoint-iolc
description: IOLC on the single flexible joint, lifting the link from horizontal by
  0.5 rad; true states vs the TDO (paper form and input-aware, gains designed from error
  poles) vs numerical differentiation vs every other estimator kind.
plant: {model: ../assets/flexjoint.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest           # link horizontal (q1 = π/2), the spring holding m g l
duration: 2.0
control: {rate: 1000}
reference: {kind: step, target: [2.0708], model_poles: [-20, -20, -20, -20]}
sensor: {resolver: {counts_per_rev: 4096, side: joint}, seed: 0}
# IOLC on the controller's model (exact here); tracking poles equal to the reference model's.
controller: {kind: iolc, poles: [-20, -20, -20, -20]}
divergence: {max_abs_state: 1.0e4}
variants:
  - {name: oracle, observer: {kind: oracle}}
  # error poles −300 −100 −60 −40 −20 rad/s (docs/theory.md §4.3), the first solution
  - {name: tdo, observer: {kind: tdo, gains: {poles: [[-300, -100, -60, -40, -20]]}}}
  - {name: tdo-ia, observer: {kind: tdo-ia, gains: {poles: [[-300, -100, -60, -40, -20]]}}}
  - {name: numdiff, observer: {kind: numdiff}}
  # the estimator family of docs/theory.md §12, one each, at a hand-picked parameter
  # (`tdo-mj analyze` gives their verdicts; tdo-mj compare tunes them open loop instead)
  - {name: red, observer: {kind: red, lipschitz: 1.0e14}}
  - {name: eso, observer: {kind: eso, omega: 1000}}
  - {name: eso-ia, observer: {kind: eso-ia, omega: 1500}}
  - {name: hgo, observer: {kind: hgo, epsilon: 0.001}}
  - {name: kalman, observer: {kind: kalman, q: 1.0e17}}
  - {name: algebraic, observer: {kind: algebraic, window: 10}}
  - {name: ekf, observer: {kind: ekf}}
