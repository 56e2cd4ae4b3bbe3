# [14.28]: computed torque with a model error. The error no longer obeys [14.25] (so those checks
# are off here); the chapter's claim is that it is driven by the modelling error through the
# closed loop, so it shrinks as the gains grow. Two-link arm tracking sines, the plant's inertial
# parameters 30% off the controller's belief; omega swept: max |e| over the second half must fall.
#   .venv/bin/mocosim batch scenarios/batch_ct_model_error.yaml -j 2
name: batch_ct_model_error
base: planar2_computed_torque.yaml
set:
  duration: 2
  plant.model.param_error: 0.3
  trajectory: {kind: sines, amplitude: [[0.3, 0.4], [0, 0], [0, 0]], omega: 3.0, q_offset: [0.35, 0.55]}
  checks: {error_dynamics: false, exponential_rate: false, converges: {eps: 0.05, t_settle: 1.0}}
sweep:
  grid:
    controller.omega: [5, 10, 20, 40]
claims:
  - metric: max_error_after_half
    decreases_with: controller.omega
    why: "[14.28]: the modelling error through a stiffer loop"
report:
  metric: max_error_after_half
