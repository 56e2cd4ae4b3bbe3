# Passivity-based tracking of Paden and Panja [14.57]: closed loop Kp e + Kd e_dot = tau [14.58].
name: ur5_paden_panja
robot: ur5
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0
controller:
  law: paden_panja
  Kp: [400, 400, 400, 40, 40, 10]
  Kd: [40, 40, 40, 4, 4, 0.5]
trajectory:
  kind: sines
  amplitude: [[0.3, 0.2, 0.2, 0.3, 0.3, 0.3], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]
  omega: 3.0
