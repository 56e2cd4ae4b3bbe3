# Computed torque, position scheme: w = Kp (q_d - q) - Kd dq [14.29], so that
# q_ddot + Kd q_dot + Kp q = Kp q_d [14.30] (a critically damped second order per joint).
name: panda_ct_position
robot: panda
period: 1ms
duration: 2 s
plant:
  q0: home
controller:
  law: computed_torque_position
  omega: 8
trajectory:
  kind: constant
  q_goal: [0.3, -0.5, 0.2, -2.0, 0.1, 1.7, 0.5]
