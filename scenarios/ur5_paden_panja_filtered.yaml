# Paden-Panja with the filtered error e~ (de~/dt = -Lambda e~ + e_dot) [14.67]: a strictly
# positive real feedforward block [14.66].
name: ur5_paden_panja_filtered
robot: ur5
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0
controller:
  law: paden_panja_filtered
  Kp: [400, 400, 400, 40, 40, 10]
  Kd: [40, 40, 40, 4, 4, 0.5]
  Lambda: 10
trajectory:
  kind: sines
  amplitude: [[0.3, 0.2, 0.2, 0.3, 0.3, 0.3], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]
  omega: 3.0
