# Velocity from numerical differentiation of a quantized encoder (§14.7): 2^16 counts per
# revolution, a filtered backward difference (T_f = 2 ms), and PD + gravity [14.12].
name: puma560_pd_differentiated
robot: puma560
period: 1ms
duration: 3 s
plant:
  q0: qn
  encoder_resolution: 9.587379924285257e-05
controller:
  law: pd_gravity
  velocity: differentiated
  velocity_filter: 2ms
  Kp: [800, 800, 800, 60, 60, 60]
  Kd: [60, 60, 60, 4, 4, 4]
trajectory:
  kind: constant
  q_goal: [0.2, 0.6, 2.9, 0.3, 0.5, 0.2]
checks:
  converges: {eps: 0.05, t_settle: 1.5}   # Coulomb friction leaves a static error PD cannot remove
