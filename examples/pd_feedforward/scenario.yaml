# The installed law pd_feedforward on the panda, regulation from home to home + 0.2 rad: its claims
# (V = E + U* of [14.55] non-increasing, V_dot = -q_dot^T Kd q_dot, convergence) hold.
name: panda_pd_feedforward
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0
controller:
  law: pd_feedforward
  Kp: [300, 250, 300, 250, 40, 40, 20]
  Kd: [30, 25, 30, 25, 4, 4, 2]
trajectory:
  kind: constant
  q_goal: [0.2, -0.585, 0.2, -2.156, 0.2, 1.771, 0.985]
checks:
  converges: {eps: 1.0e-3, t_settle: 2.0}
