# hostile (exit 2): an alias to an unknown key (in an otherwise valid scenario)
# error: name2: unknown key
name: &a x
name2: *a
duration: 0.05
plant: {model: ../../assets/scara.xml, backend: mujoco, physics_dt: 0.0001}
initial_state: rest
control: {rate: 1000}
reference: {kind: step, target: [1.0, 1.0], model_poles: [-15, -15]}
sensor: {resolver: {counts_per_rev: 4096, gear: [100, 80], side: motor}, seed: 0}
controller: {kind: tdc, poles: [-15, -15]}
variants:
- {name: oracle, observer: {kind: oracle}}
