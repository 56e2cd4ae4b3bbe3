# The joint-space route for a task-space motion: q_d = g(X_d) [14.18] by inverse geometry,
# dq_d = J^+ dX_d [14.19], ddq_d = J^+ (ddX_d - J_dot dq_d) [14.20], then a joint PID [14.5]
# with the triple-pole tuning [14.10] and gravity handled by the integral.
name: ur5_task_joint_pid
robot: ur5
period: 1ms
duration: 4 s
plant:
  q0: home
controller:
  law: pid
  omega: 12
  e_int_max: 0.3
trajectory:
  kind: task_quintic
  dp: [0.15, -0.1, 0.1]
  t_start: 0.3
  T: 2.0
checks:               # a project expectation (the chapter makes no claim for this law)
  converges: {}
