# PD with the constant gravity compensation Q(q_d) [14.56] (Kp large enough, [14.55]).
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
  Kp: [300, 250, 300, 250, 40, 40, 20]
  Kd: [30, 25, 30, 25, 4, 4, 2]
trajectory:
  kind: constant
  q_goal: [0.2, -0.585, 0.2, -2.156, 0.2, 1.771, 0.985]
