# Computed torque, joint-space tracking [14.22]+[14.24], gains from omega and xi [14.26].
# Claim: with an exact model the error obeys e'' + Kd e' + Kp e = 0 [14.25].
name: panda_computed_torque
robot: panda
period: 1ms
duration: 2 s
plant:
  q0: home
  dq0: 0
controller:
  law: computed_torque
  omega: 20        # rad/s: Kp = omega^2, Kd = 2 xi omega
  xi: 1
trajectory:
  kind: quintic
  q_goal: [0.5, -0.3, 0.4, -1.8, 0.3, 1.9, 0.2]
  t_start: 0.2
  T: 1.2
