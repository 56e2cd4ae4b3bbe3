# The generic form: units (FMU files or built-in blocks) and connections, for bringing your own
# FMUs. Here the built-in plant and PD + gravity law, the controller at half the rate, with
# 0.5 ms of sensor latency (the remainder splits the controller's step).
period: 1ms
duration: 1 s
robot: panda                 # enables the 3D view of the unit named `plant`
units:
  - {name: plant, fmu: {kind: plant, name: rigid, robot: panda}, values: {friction: 0, q0: [0, -0.5, 0, -2.0, 0, 1.6, 0.8]}}
  - {name: ctrl, fmu: {kind: law, name: pd_gravity, robot: panda}, period: 2ms,
     values: {Kp: [300, 250, 300, 250, 40, 40, 20], Kd: [30, 25, 30, 25, 4, 4, 2], q_d: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}}
connections:
  - {from: plant.q, to: ctrl.q, latency: 0.5ms}
  - {from: plant.dq, to: ctrl.dq, latency: 0.5ms}
  - {from: ctrl.tau, to: plant.tau}
record: [ctrl.V]
