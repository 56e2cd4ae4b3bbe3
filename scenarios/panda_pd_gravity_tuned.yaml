# PD + gravity compensation [14.12] with its gains from one bandwidth omega: Kp = a omega^2,
# Kd = 2 a omega per joint, a_j = max A_jj (as the triple-pole tuning [14.10] sizes them).
# The base of the latency sweeps (they vary controller.omega); same claims as panda_pd_gravity.
name: panda_pd_gravity_tuned
robot: panda
period: 1ms
duration: 3 s
plant:
  q0: home
  friction: 0          # the chapter's proof assumes no friction
controller:
  law: pd_gravity
  omega: 10            # rad/s (at 20 the first torque exceeds the panda's limits)
trajectory:
  kind: constant
  q_goal: [0.2, -0.585, 0.2, -2.156, 0.2, 1.771, 0.985]   # home + 0.2 rad
checks:
  converges: {eps: 1.0e-3, t_settle: 2.0}
