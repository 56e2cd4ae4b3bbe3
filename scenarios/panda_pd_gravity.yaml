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
  Kp: [600, 600, 600, 600, 250, 150, 50]
  Kd: [50, 50, 50, 50, 20, 12, 4]
trajectory:
  kind: constant
  q_goal: [0.4, -0.4, 0.3, -2.0, 0.2, 1.9, 0.6]
latency:
  sensor: 0 ms
  actuator: 0 ms
