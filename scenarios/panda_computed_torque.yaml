# Computed torque, joint-space tracking [14.22]+[14.24], gains from omega and xi [14.26].
# Claim: with an exact model the error obeys e'' + Kd e' + Kp e = 0 [14.25].
name: panda_computed_torque
robot: panda
period: 1ms
duration: 2 s
plant:
  q0: [0.05, -0.735, 0.05, -2.306, 0.05, 1.621, 0.835]   # home + 0.05 rad: e(0) = -0.05 rad
  dq0: 0
controller:
  law: computed_torque
  omega: 20        # rad/s: Kp = omega^2, Kd = 2 xi omega
  xi: 1
trajectory:
  kind: quintic
  q_start: home
  q_goal: [0.5, -0.3, 0.4, -1.8, 0.3, 1.9, 0.2]
  t_start: 0.2
  T: 1.2
checks:
  error_dynamics: {}           # e(t) against the solution of [14.25] from e(0), e_dot(0)
  exponential_rate: {rate: 10} # omega = 20 rad/s, critically damped: |e| ~ (1 + omega t) e^-omega t
  converges: {eps: 1.0e-3, t_settle: 0.5}
