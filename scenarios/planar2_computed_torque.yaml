# Computed torque [14.22]+[14.24] on the two-link arm, regulation from a 0.05 rad offset: with an
# exact model and no delay the error obeys [14.25]; the loop is, per joint, a double integrator
# under PD whose exact delay margin (sampled, zero-order hold) is 31.87 ms at omega = 20, xi = 1,
# h = 1 ms (`mocosim margin` finds it; the gate runs it at half and at 1.25 times that delay).
name: planar2_computed_torque
robot: planar2
period: 1ms
duration: 3 s
plant:
  q0: [0.35, 0.55]
controller:
  law: computed_torque
  omega: 20        # rad/s: Kp = omega^2, Kd = 2 xi omega
  xi: 1
trajectory:
  kind: constant
  q_goal: [0.3, 0.5]
latency:
  initial: first   # the delayed torque path holds the first command: no start-up bump
checks:
  error_dynamics: {}
  exponential_rate: {}
  converges: {eps: 1.0e-3, t_settle: 2.0}
