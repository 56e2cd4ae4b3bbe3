# Slotine & Li, Applied Nonlinear Control, example 9.2: the passivity-based adaptive law
# [14.87] + [14.96] on the two-link arm (Slotine and Li, Applied Nonlinear Control, example 9.2).
# q_d = [30 deg, 45 deg] (1 - cos 2 pi t), Lambda = 20, K_D = 100, chi_hat(0) = 0, 3 s.
name: planar2_adaptive_slotine_li
robot: planar2
period: 1ms
duration: 3 s
plant:
  q0: zero
controller:
  law: adaptive_slotine_li
  Lambda: 20
  Kd: 100
  gamma: 0.5
  estimate0: 1      # a_hat(0) = 0
  adapt: 2          # the inertial parameters (the plant has no friction, no rotor)
trajectory:
  kind: sines       # a (1 - cos w t) from q(0) = 0 with the default phase -pi/2
  amplitude: [[0.5235987755982988, 0.7853981633974483], [0, 0], [0, 0]]
  omega: 6.283185307179586
