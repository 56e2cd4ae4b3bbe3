# Resolved acceleration control [14.33]-[14.35] of the redundant 7-DOF panda: a damped
# generalized inverse of J and a null-space term that holds the elbow near its start. Checked:
# the task error dynamics [14.36] (position part) and, after the move, the self motion dying out
# (`--set controller.Kn=0 --set controller.Dn=0` keeps it going).
name: panda_task_computed_torque
robot: panda
period: 1ms
duration: 4 s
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
