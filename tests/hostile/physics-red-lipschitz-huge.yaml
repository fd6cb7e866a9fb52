# hostile (exit 0): the robust exact differentiator with L_f = 1e300 (explicit Euler) drives u to 1e295 on the SCARA, which MuJoCo zeroes (BADCTRL): diverged, not "ok"
name: physics-red-lipschitz-huge
description: TDC on the SCARA fed by RED with an absurd Lipschitz constant.
plant: {model: ../../assets/scara.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest
duration: 0.2
control: {rate: 1000}
reference: {kind: step, target: [1.0471976, 1.0471976], model_poles: [-15, -15]}
sensor: {resolver: {counts_per_rev: 4096, gear: [100, 80], side: motor}, noise_std: [0, 0], seed: 0}
controller: {kind: tdc, poles: [-15, -15], model_scale: 1.0}
variants:
  - {name: red, observer: {kind: red, lipschitz: 1.0e300, discretisation: euler}}
