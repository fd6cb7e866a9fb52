# hostile (exit 2): a Kalman filter's measurement std of 1e300 (R = r² overflows)
# error: variants[0].observer.r:
name: kalman-r
plant:
  model: ../../assets/scara.xml
duration: 0.05
reference:
  kind: step
  target: [1.0, 1.0]
  model_poles: [-15, -15]
controller:
  kind: tdc
  poles: [-15, -15]
variants:
- name: kalman
  observer: {kind: kalman, q: 1.0e+10, r: 1.0e+300}
