# PD with the constant gravity compensation Q(q_d) [14.56]: asymptotically stable when every
# Kp_j > ||dQ(q)/dq|| (its 2-norm, over the workspace; the validator checks the condition).
name: panda_pd_gravity_desired
robot: panda
period: 1ms
duration: 4 s
plant:
  q0: home
  friction: 0
controller:
  law: pd_gravity
  gravity_at_desired: 1
  Kp: [300, 250, 300, 250, 80, 80, 80]   # every Kp_j > max ||dQ/dq|| = 66.8 over the workspace ([14.56]; `validate` prints it)
  Kd: [30, 25, 30, 25, 4, 4, 2]
trajectory:
  kind: constant
  q_goal: [0.2, -0.585, 0.2, -2.156, 0.1, 1.671, 0.885]   # home + 0.2 rad (0.1 on the wrist: its torque limits)
