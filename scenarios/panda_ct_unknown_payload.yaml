# Computed torque [14.22] when the robot carries 3 kg the controller does not know: the
# modelling error excites the error equation [14.28]; the integral action on w (footnote of
# [14.24]) removes the static part of it.
name: panda_ct_unknown_payload
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  model:
    payload: {mass: 3.0, com: [0, 0, 0.05]}
controller:
  law: computed_torque
  omega: 20
  Ki: 4000
trajectory:
  kind: quintic
  q_goal: [0.5, -0.3, 0.4, -1.8, 0.3, 1.9, 0.2]
  t_start: 0.2
  T: 1.2
checks:
  converges: {eps: 0.05, t_settle: 1.5}
