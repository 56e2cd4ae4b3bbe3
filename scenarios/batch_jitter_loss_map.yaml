# Where random delays and lost samples break computed torque: the two-link arm at omega = 800 1/s,
# xi = 0.3, h = 1 ms, its torque delayed by a delay drawn per sample uniform over [0, high] and lost
# with probability p. The report's stability map draws the mean-square and almost-sure boundaries of
# the loop's error equation (pipeline/validation/jitter.py) next to what the runs did (docs: Timing).
#   .venv/bin/mocosim batch scenarios/batch_jitter_loss_map.yaml -j 2
name: batch_jitter_loss_map
bases: [planar2_computed_torque.yaml]
set:
  controller.omega: 800
  controller.xi: 0.3
  latency.actuator: {dist: uniform, low: 0ms, high: 0.3ms}
  checks: {converges: {eps: 1.0e-3, t_settle: 2.0}, error_dynamics: false, exponential_rate: false, bounded: false}
sweep:
  grid:
    latency.actuator.high: [0.05ms, 0.15ms, 0.25ms, 0.35ms, 0.45ms, 0.55ms]
    latency.loss.actuator: [0.0, 0.05, 0.1, 0.15]
report:
  map: [latency.actuator.high, latency.loss.actuator]
  check: converges      # green: |e| < 1e-3 rad after 2 s
  metric: max_error_after_half
