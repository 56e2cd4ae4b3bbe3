# The gate of the installed law: its claims hold, and 4.5 ms on the torque path breaks them.
runs:
  - scenario: scenario.yaml
  - scenario: scenario.yaml
    name: panda_pd_feedforward_actuator_latency_4.5ms
    set: {latency.actuator: 4.5ms, latency.initial: first}
    expect: {lyapunov_nonincreasing: fail, vdot_bound: fail, converges: fail, bounded: fail}
