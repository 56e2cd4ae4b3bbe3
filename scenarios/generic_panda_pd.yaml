# The generic form: units (FMU files or built-in blocks) and connections, for bringing your own
# FMUs. Here the built-in plant and PD + gravity law, the controller at half the rate (it holds its
# torque 2 ms). A built-in law unit claims its own law's claims ([14.11]-[14.16]) by default; any
# other controller declares them under `claims:` (Validate your own controller). A sensor latency on
# q and dq (`latency: 4.5ms` on their connections) breaks them: `mocosim validate` says where.
period: 1ms
duration: 1 s
robot: panda                 # the 3D view of the unit named `plant`, and the true model the claims are judged with
units:
  - {name: plant, fmu: {kind: plant, name: rigid, robot: panda}, values: {friction: 0, q0: [0, -0.5, 0, -2.0, 0, 1.6, 0.8]}}
  - {name: ctrl, fmu: {kind: law, name: pd_gravity, robot: panda}, period: 2ms,
     values: {Kp: [300, 250, 300, 250, 40, 40, 20], Kd: [30, 25, 30, 25, 4, 4, 2], q_d: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}}
connections:
  - {from: plant.q, to: ctrl.q}
  - {from: plant.dq, to: ctrl.dq}
  - {from: ctrl.tau, to: plant.tau}
record: [ctrl.V]
