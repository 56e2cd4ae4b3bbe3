# PID in task space mapped by J^T (Fig. 14.2) with gravity compensation: the tool moves
# 15 cm along a straight line, the orientation held.
name: panda_task_pid
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0
controller:
  law: task_pid
  Kp: [2000, 2000, 2000, 200, 200, 200]
  Kd: [80, 80, 80, 8, 8, 8]
  Ki: [500, 500, 500, 0, 0, 0]
  Dq: 2.0
trajectory:
  kind: task_quintic
  dp: [0.1, 0.1, -0.05]
  t_start: 0.2
  T: 1.5
checks:               # a project expectation (the chapter makes no claim for this law)
  converges: {}
