# Sadegh-Horowitz desired compensation [14.105] + [14.106]: regressor on the desired state.
name: planar2_adaptive_desired
robot: planar2
period: 1ms
duration: 3 s
plant:
  q0: zero
controller:
  law: adaptive_desired_compensation
  Lambda: 20
  Kd: 100
  Kp: 400
  Kn: 20
  gamma: 0.5
  estimate0: 1
  adapt: 2
trajectory:
  kind: sines
  amplitude: [[0.5235987755982988, 0.7853981633974483], [0, 0], [0, 0]]
  omega: 6.283185307179586
checks:               # a project expectation (the chapter makes no claim for this law)
  converges: {}
