# hostile (exit 0): a plug-in observer whose d_hat turns NaN at its fifth update (IOLC does not use d_hat, so u stays finite): diverged with the reason, not complete with a null metric
name: physics-plugin-nan-dhat
description: the single flexible joint's IOLC with a plug-in observer that reports NaN d_hat.
plant: {model: ../../assets/flexjoint.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest
duration: 0.05
control: {rate: 1000}
reference: {kind: step, target: [2.0708], model_poles: [-20, -20, -20, -20]}
sensor: {resolver: {counts_per_rev: 4096, side: joint}, seed: 0}
controller: {kind: iolc, poles: [-20, -20, -20, -20]}
variants:
  - {name: single, observer: {kind: plugin, class: "physics_plugins:NanDhat"}}
  - {name: lanes, observer: {kind: plugin, class: "physics_plugins:NanDhatLanes"}}
