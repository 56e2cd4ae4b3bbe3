# The robot picks up 3 kg the controller does not know; only the payload-carrying last body's
# parameters adapt (adapt: 1, the option noted under [14.106]), law [14.98] + [14.96].
name: ur5_adaptive_payload
robot: ur5
period: 1ms
duration: 4 s
plant:
  q0: home
  friction: 0
  model:
    payload: {mass: 3.0, com: [0, 0, 0.05]}
controller:
  law: adaptive_slotine_li_kp
  Lambda: 10
  Kd: [50, 50, 50, 5, 5, 0.5]
  Kp: [200, 200, 200, 20, 20, 5]
  gamma: 2.0
  adapt: 1
trajectory:
  kind: sines
  amplitude: [[0.3, 0.3, 0.3, 0.3, 0.3, 0.3], [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], [0, 0, 0, 0, 0, 0]]
  omega: [[2.0, 2.0, 2.0, 2.0, 2.0, 2.0], [5.0, 5.0, 5.0, 5.0, 5.0, 5.0], [1, 1, 1, 1, 1, 1]]
checks:
  converges: {eps: 0.03, t_settle: 2.0}
