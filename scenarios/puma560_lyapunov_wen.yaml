# Wen's Lyapunov-based law [14.71] (variant 72 and 73 by --set controller.variant=72).
# The proofs assume no friction: the plant has none and the law compensates none (with the
# PUMA's Coulomb friction, compensating sign(dq) one sample late leaves a ~0.02 rad error).
name: puma560_lyapunov_wen
robot: puma560
period: 1ms
duration: 3 s
plant:
  q0: qn
  friction: 0
controller:
  law: lyapunov_wen
  variant: 71
  friction_comp: 0
  Kp: [400, 400, 400, 50, 50, 50]
  Kd: [60, 60, 60, 5, 5, 5]
trajectory:
  kind: sines
  amplitude: [[0.3, 0.3, 0.3, 0.3, 0.3, 0.3], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]
  omega: 2.0
