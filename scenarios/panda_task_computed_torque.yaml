# Resolved acceleration control [14.33]-[14.35] of the redundant 7-DOF panda: a damped
# generalized inverse of J and a null-space term that holds the elbow near its start.
name: panda_task_computed_torque
robot: panda
period: 1ms
duration: 2.5 s
plant:
  q0: home
controller:
  law: task_computed_torque
  omega: 20
  q_rest: home
trajectory:
  kind: task_quintic
  dp: [0.1, 0.15, -0.1]
  t_start: 0.2
  T: 1.5
