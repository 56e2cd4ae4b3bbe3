# Passivity-based tracking with the reference velocity dq_r = dq_d + Lambda e [14.69]:
# V = 1/2 e_r^T A e_r + 1/2 e^T Kp e decreases, V_dot = -e_r^T Kd e_r - e^T Lambda Kp e [14.104].
name: panda_passivity
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0
controller:
  law: passivity_reference_velocity
  Kp: [300, 300, 300, 300, 100, 100, 50]
  Kd: [30, 30, 30, 30, 10, 10, 5]
  Lambda: 5
trajectory:
  kind: quintic
  q_goal: [0.5, -0.3, 0.4, -1.8, 0.3, 1.9, 0.2]
  t_start: 0.2
  T: 1.5
