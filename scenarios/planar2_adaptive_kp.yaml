# The passivity-based adaptive law with Kp [14.98] + [14.96]; Lyapunov function [14.103].
name: planar2_adaptive_kp
robot: planar2
period: 1ms
duration: 3 s
plant:
  q0: zero
controller:
  law: adaptive_slotine_li_kp
  Lambda: 20
  Kd: 100
  Kp: 400
  gamma: 0.5
  estimate0: 1
  adapt: 2
trajectory:
  kind: sines
  amplitude: [[0.5235987755982988, 0.7853981633974483], [0, 0], [0, 0]]
  omega: 6.283185307179586
