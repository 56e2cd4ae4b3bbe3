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
  Kp: [600, 600, 600, 600, 250, 150, 50]
  Kd: [50, 50, 50, 50, 20, 12, 4]
trajectory:
  kind: constant
  q_goal: [0.4, -0.4, 0.3, -2.0, 0.2, 1.9, 0.6]
