# Decentralised joint PID [14.5] tuned by the triple pole [14.10] (a_j = max A_jj, with the
# PUMA's large reflected rotor inertia), rest-to-rest quintic, friction in the plant.
# The integral is frozen for large errors and near zero (notes under [14.10]).
name: puma560_pid
robot: puma560
period: 1ms
duration: 4 s
plant:
  q0: qn
controller:
  law: pid
  omega: [15, 15, 15, 20, 20, 20]
  e_int_max: 0.2
  e_int_min: 1.0e-5
trajectory:
  kind: quintic
  q_goal: [0.3, 0.5, 2.9, 0.2, 0.6, -0.3]
  t_start: 0.2
  T: 2.0
checks:               # project expectations: the chapter gives a tuning [14.10], not a proof
  converges: {}
  no_overshoot: {}
