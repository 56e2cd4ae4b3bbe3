# Craig's adaptive computed torque [14.74] + [14.84], from a belief 30% off: the joint
# accelerations it needs are measured (the plant's ddq, an ideal accelerometer), and A_hat stays
# positive definite along the run, so V = x^T P x + chi~^T F chi~ [14.81] must not increase
# (V_dot = -x^T x [14.85]). `--set controller.acceleration=0` estimates them instead (the
# backward difference of q_dot: the claims become "not applicable"); gamma 5 drives A_hat singular.
name: planar2_adaptive_computed_torque
robot: planar2
period: 1ms
duration: 6 s
plant:
  q0: zero
controller:
  law: adaptive_computed_torque
  model:
    param_error: -0.3
  omega: 10
  gamma: 1.0
  adapt: 2
  acceleration: 1 # measured: the plant's ddq (0: the backward difference of dq, filtered by T_acc)
  T_acc: 0
trajectory:
  kind: sines
  amplitude: [[0.5235987755982988, 0.7853981633974483], [0, 0], [0, 0]]
  omega: 6.283185307179586
checks:
  converges: {eps: 0.05, t_settle: 4.0}
