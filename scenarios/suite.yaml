# The CI validation gate: every law of the chapter, with the verdicts its claims should get,
# including runs built to break them (latency, an unknown payload, a claim the chapter does
# not make). Unlisted checks must pass (or be skipped as not judged: a claim "not applicable"
# because the run violates its conditions must be listed as `skip`), and at least one claim must be judged
# (`claims: none` says a run is built to judge none). `mocosim gate scenarios/suite.yaml`.
runs:
  # PID and PD
  - scenario: puma560_pid.yaml
  - scenario: panda_pd_gravity.yaml
  - scenario: panda_pd_gravity_desired.yaml
  - scenario: panda_pd_gravity.yaml            # 4.5 ms on the torque path: V_dot <= 0 breaks
    name: panda_pd_gravity_actuator_latency_4.5ms
    set: {latency.actuator: 4.5ms, latency.initial: first}
    expect: {lyapunov_nonincreasing: fail, vdot_bound: fail, converges: fail, bounded: fail}
  - scenario: panda_pd_gravity_tuned.yaml       # gains from one bandwidth omega = 10 rad/s
  - scenario: panda_pd_gravity_tuned.yaml       # omega = 80: gains too high for the 1 ms period, diverges at 0 ms
    name: panda_pd_gravity_tuned_omega_80
    set: {controller.omega: 80, duration: 0.5}
    expect: {run: ended_early, lyapunov_nonincreasing: fail, vdot_bound: fail, converges: fail, bounded: fail}
  - scenario: puma560_pd_differentiated.yaml   # friction and a differentiated encoder: no V_dot identity; V
    expect: {vdot_bound: fail}                 # still decreases, thanks to the friction's dissipation
  - scenario: puma560_pd_differentiated.yaml   # without friction the differentiated velocity breaks V_dot <= 0:
    name: puma560_pd_differentiated_no_friction   # the proof needs the measured q_dot
    set: {plant.friction: 0, checks: {converges: false}}
    expect: {lyapunov_nonincreasing: fail, vdot_bound: fail}
  # task space
  - scenario: panda_task_pid.yaml
  - scenario: ur5_task_joint_pid.yaml
  - scenario: panda_task_computed_torque.yaml   # [14.36] and the self motion dying out (NOTE under [14.36])
  - scenario: panda_task_computed_torque.yaml   # [14.36] from 9 mm off the line: the decay itself
    name: panda_task_computed_torque_offset
    set: {trajectory.q_start: home, plant.q0: [0.03, -0.755398, 0.0, -2.326194, 0.0, 1.570796, 0.785398]}
  - scenario: panda_task_computed_torque.yaml   # no null-space term: the self motion persists
    name: panda_task_computed_torque_no_null_space
    set: {controller.Kn: 0, controller.Dn: 0}
    expect: {null_space_motion: fail}
  # computed torque
  - scenario: panda_computed_torque.yaml
  - scenario: panda_computed_torque.yaml      # the same claims with the native (C++) plant
    name: panda_computed_torque_native_plant
    set: {plant.backend: native}
  - scenario: panda_computed_torque.yaml      # ... and native plant, trajectory and law, one RK4 step per period
    name: panda_computed_torque_native
    set: {plant.backend: native, trajectory.backend: native, controller.backend: native, plant.h_int: 0.001}
  - scenario: panda_pd_gravity.yaml           # PD + gravity [14.12], natively
    name: panda_pd_gravity_native
    set: {plant.backend: native, trajectory.backend: native, controller.backend: native}
  - scenario: panda_passivity.yaml            # Slotine-Li [14.69], natively
    name: panda_passivity_native
    set: {plant.backend: native, trajectory.backend: native, controller.backend: native}
  - scenario: planar2_computed_torque.yaml      # inside its exact delay margin (31.87 ms): half of it
    name: planar2_computed_torque_latency_16ms
    set: {latency.actuator: 16ms, duration: 6, checks: {converges: {eps: 2.0e-3, t_settle: 5.0}}}
    expect: {converges: pass, error_dynamics: fail}   # converges, but not as [14.25] says
  - scenario: planar2_computed_torque.yaml      # beyond it: 1.25 times the margin
    name: planar2_computed_torque_latency_40ms
    set: {latency.actuator: 40ms}
    expect: {run: ended_early, converges: fail, error_dynamics: fail, exponential_rate: fail, bounded: fail}
  - scenario: planar2_computed_torque.yaml
  - scenario: panda_ct_position.yaml
  - scenario: panda_ct_predictive.yaml
  - scenario: panda_ct_predictive.yaml         # [14.31] puts A(q_d), H(q_d, q_d') for A(q), H(q, q'): exact on the
    name: panda_ct_predictive_offset           # trajectory only; from 0.05 rad off it, e no longer obeys [14.25]
    set: {plant.q0: [0.05, -0.735, 0.05, -2.306, 0.05, 1.621, 0.835], trajectory.q_start: home}
    expect: {error_dynamics: fail}
  - scenario: panda_ct_unknown_payload.yaml    # a 3 kg payload, with integral action: [14.25] is the error equation
    expect: {error_dynamics: skip, exponential_rate: skip}   # of [14.24] without it (not applicable); e converges
  - scenario: panda_ct_unknown_payload.yaml    # the same payload without integral action: [14.28], not [14.25]
    name: panda_ct_unknown_payload_no_integral
    set: {controller.Ki: 0}
    expect: {error_dynamics: fail, exponential_rate: fail, converges: fail}   # e(0) = 0, and e grows to 0.17 rad
  # passivity-based and Lyapunov-based
  - scenario: ur5_paden_panja.yaml
  - scenario: ur5_paden_panja_filtered.yaml
  - scenario: ur5_paden_panja_filtered.yaml    # "we cannot conclude that e -> 0" (§14.5.4): from an
                                               # initial offset, e = const, e~ = 0 is an equilibrium
    name: ur5_paden_panja_filtered_e_to_zero
    set: {plant.q0: [0.1, -1.4708, 1.6708, -1.4708, -1.4708, 0.1], trajectory.q_offset: home,
          checks: {converges: {eps: 0.01, t_settle: 1.5, signal: e}}}   # e itself, not (e~, e_dot)
    expect: {converges: fail}
  - scenario: panda_passivity.yaml
  - scenario: panda_passivity.yaml             # one period of delay already breaks the V_dot identity
    name: panda_passivity_actuator_latency_1ms  # [14.104] on 46% of the steps (the torque path holds the first
    set: {latency.actuator: 1ms, latency.initial: first,   # command: no start-up bump). V itself exceeds the
          checks: {lyapunov_nonincreasing: false}}         # hold's bound on one step by 3e-12 J: too close to call
    expect: {vdot_bound: fail}
  - scenario: panda_passivity.yaml             # two periods: the light wrist joint diverges within 0.5 s
    name: panda_passivity_actuator_latency_2ms
    set: {latency.actuator: 2ms, latency.initial: first}
    expect: {run: ended_early, lyapunov_nonincreasing: fail, vdot_bound: fail, converges: fail, bounded: fail,
             passivity: fail}   # the delayed block B2 is no longer passive ([14.70], e_r analogue of [14.64])
  - scenario: panda_passivity.yaml             # far beyond: 60 ms, the robot diverges and the run ends early
    name: panda_passivity_actuator_latency_60ms
    set: {latency.actuator: 60ms}
    expect: {run: ended_early, lyapunov_nonincreasing: fail, vdot_bound: fail, converges: fail, bounded: fail,
             passivity: fail}
  - scenario: puma560_lyapunov_wen.yaml        # [14.71]; [Wen 88]: exponentially stable
  - scenario: puma560_lyapunov_wen.yaml        # [14.72]
    name: puma560_lyapunov_wen_72
    set: {controller.variant: 72}
  - scenario: puma560_lyapunov_wen.yaml        # [14.73]
    name: puma560_lyapunov_wen_73
    set: {controller.variant: 73}
  - scenario: puma560_lyapunov_wen.yaml        # from 0.05 rad off the reference: the decay itself
    name: puma560_lyapunov_wen_offset
    set: {plant.q0: [0.05, 0.8354, 3.1916, 0.05, 0.8354, 0.05], trajectory.q_offset: qn}
  - scenario: puma560_lyapunov_wen.yaml        # [14.72] from the offset
    name: puma560_lyapunov_wen_72_offset
    set: {controller.variant: 72, plant.q0: [0.05, 0.8354, 3.1916, 0.05, 0.8354, 0.05], trajectory.q_offset: qn}
  - scenario: puma560_lyapunov_wen.yaml        # 3 ms on the torque path: V grows (at 0.87 s, not the start)
    name: puma560_lyapunov_wen_actuator_latency_3ms
    set: {latency.actuator: 3ms, latency.initial: first, plant.q0: [0.05, 0.8354, 3.1916, 0.05, 0.8354, 0.05],
          trajectory.q_offset: qn}
    expect: {lyapunov_nonincreasing: fail, vdot_bound: fail}
  # adaptive
  - scenario: planar2_adaptive_slotine_li.yaml
  - scenario: planar2_adaptive_kp.yaml
  - scenario: planar2_adaptive_desired.yaml
  - scenario: planar2_adaptive_computed_torque.yaml   # [14.85] with measured accelerations
  - scenario: planar2_adaptive_computed_torque.yaml   # the backward difference instead: not applicable
    name: planar2_adaptive_computed_torque_estimated_acceleration
    set: {controller.acceleration: 0}
    expect: {lyapunov_nonincreasing: skip, vdot_bound: skip, converges: skip, claims: none}   # no claim judged: no pass
  - scenario: planar2_adaptive_computed_torque.yaml   # gamma 5: A_hat turns singular at 1.78 s: the claims
    name: planar2_adaptive_computed_torque_singular_estimate   # are not applicable, and the estimate leaves
    set: {controller.gamma: 5.0}                               # the bound V(0) puts on chi~
    expect: {lyapunov_nonincreasing: skip, vdot_bound: skip, converges: skip, bounded: fail, claims: none}
  - scenario: planar2_adaptive_computed_torque.yaml   # 3 ms on the torque path: V grows (after the start)
    name: planar2_adaptive_computed_torque_actuator_latency_3ms
    set: {latency.actuator: 3ms, latency.initial: first}
    expect: {lyapunov_nonincreasing: fail, vdot_bound: fail}
  - scenario: ur5_adaptive_payload.yaml
  # global claims tried globally: seeded initial states (the scenario's q0 + a uniform draw of
  # +-spread rad per joint, within the joint limits), every one of which must hold
  - scenario: planar2_adaptive_kp.yaml         # [14.104]: globally asymptotically stable
    name: planar2_adaptive_kp_global
    initial_states: {count: 4, seed: 1, spread: 1.0}
  - scenario: planar2_computed_torque.yaml     # [14.25]: exact linearisation, from anywhere
    name: planar2_computed_torque_global
    initial_states: {count: 4, seed: 2, spread: 1.0}
  - scenario: panda_passivity.yaml             # [14.70]: e -> 0 (spread kept within the torque limits)
    name: panda_passivity_global
    initial_states: {count: 3, seed: 3, spread: 0.2}
  - scenario: panda_pd_gravity.yaml            # La Salle (after [14.16]): the only equilibrium is e = 0
    name: panda_pd_gravity_global
    initial_states: {count: 3, seed: 4, spread: 0.05}   # the first torque within the panda's limits
