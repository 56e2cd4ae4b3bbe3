# Where the chapter's claims stop holding: computed torque and PD + gravity on the panda,
# actuator latency 0 to 20 ms against the closed-loop bandwidth omega. The report's stability
# map draws the delay margin predicted for the linearised loop (a double integrator under PD
# with a delay and a zero-order hold, pipeline/validation/margins.py) next to what the runs did.
#   .venv/bin/mocosim batch scenarios/batch_latency_sweep.yaml -j 2
name: batch_latency_sweep
bases: [panda_computed_torque.yaml, panda_pd_gravity_tuned.yaml]
set:
  duration: 1.5
  latency.initial: first
  checks: {converges: {eps: 0.01, t_settle: 1.0}}
sweep:
  grid:
    latency.actuator: [0ms, 2ms, 5ms, 10ms, 15ms, 20ms]
    controller.omega: [10, 20, 40, 80]
report:
  map: [latency.actuator, controller.omega]
  check: converges      # green: |e| < 0.01 rad after 1 s
  metric: max_error_after_half
