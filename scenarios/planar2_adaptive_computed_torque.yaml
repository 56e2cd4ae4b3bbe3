# Craig's adaptive computed torque [14.74] + [14.84], from a belief 30% off: the joint
# accelerations it needs are the filtered backward difference of the measured velocity.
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
  gamma: 5.0
  adapt: 2
  T_acc: 0        # plain backward difference of dq (the plant is noise-free)
trajectory:
  kind: sines
  amplitude: [[0.5235987755982988, 0.7853981633974483], [0, 0], [0, 0]]
  omega: 6.283185307179586
checks:
  converges: {eps: 0.05, t_settle: 4.0}
