# Predictive dynamic control: A and H evaluated at the desired state [14.31]; with an
# exact model it linearises like [14.22] once q follows q_d.
name: panda_ct_predictive
robot: panda
period: 1ms
duration: 2 s
plant:
  q0: home
controller:
  law: computed_torque_predictive
  omega: 20
trajectory:
  kind: quintic
  q_goal: [0.5, -0.3, 0.4, -1.8, 0.3, 1.9, 0.2]
  t_start: 0.2
  T: 1.2
checks:                     # the a priori tolerances; from e(0) = 0 the rate claim is that |e| stays
  converges: {eps: 1.0e-3, t_settle: 0.5}   # at the hold's floor
