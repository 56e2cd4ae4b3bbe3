# PD + gravity compensation [14.12]: regulation of the panda to a fixed q_d.
# Claims: V of [14.11] does not increase (V_dot = -dq^T Kd dq [14.16]) and q -> q_d.
name: panda_pd_gravity
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0          # the chapter's proof assumes no friction
controller:
  law: pd_gravity
  Kp: [300, 250, 300, 250, 40, 40, 20]
  Kd: [30, 25, 30, 25, 4, 4, 2]
trajectory:
  kind: constant
  q_goal: [0.2, -0.585, 0.2, -2.156, 0.2, 1.771, 0.985]   # home + 0.2 rad
latency:
  sensor: 0 ms
  actuator: 0 ms
checks:
  converges: {eps: 1.0e-3, t_settle: 2.0}
