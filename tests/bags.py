"""ROS 2 bags in MCAP written by a writer that is not mocosim's (mcap-ros2-support's), from a loop
simulated here, as ros2_control's joint_state_broadcaster and forward_command_controller publish
it: /joint_states (sensor_msgs/JointState, header stamps, the joints in the broadcaster's order)
and /effort_controller/commands (std_msgs/Float64MultiArray). The loop: PD regulation of the
Slotine-Li two-link arm in a horizontal plane from its closed-form model (Slotine and Li, example
9.1), sampled with jitter, the command held until the next sample (and applied `delay` samples
late for the built-to-fail bag); a stretch of the recording lost (messages not written, the loop
running on)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

A1, A2 = 0.12 + 0.25 + 0.25 + 2.0 * 0.36 + 2.0, 0.25 + 2.0 * 0.36
A3, A4 = 1.2 * math.cos(math.pi / 6), 1.2 * math.sin(math.pi / 6)
KP, KD = np.array([400.0, 200.0]), np.array([80.0, 30.0])
Q_D = np.array([0.3, 0.5])
EPOCH = 1_700_000_000 * 10 ** 9  # ROS time of the first sample [ns]

JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
ARRAY = """std_msgs/MultiArrayLayout layout
float64[] data
================================================================================
MSG: std_msgs/MultiArrayLayout
std_msgs/MultiArrayDimension[] dim
uint32 data_offset
================================================================================
MSG: std_msgs/MultiArrayDimension
string label
uint32 size
uint32 stride
"""


def _accel(x, tau):
    q, dq = x[:2], x[2:]
    c, s = math.cos(q[1]), math.sin(q[1])
    H = np.array([[A1 + 2 * A3 * c + 2 * A4 * s, A2 + A3 * c + A4 * s], [A2 + A3 * c + A4 * s, A2]])
    h = A3 * s - A4 * c
    Cdq = np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])
    return np.concatenate([dq, np.linalg.solve(H, tau - Cdq)])


def simulate(duration=2.0, h=1e-3, jitter=0.2e-3, delay=0, seed=0, q0=(0.35, 0.55)):
    """(sample times [s], q, dq, command, applied torque) of the sampled PD loop, the torque held
    between samples (RK4, 10 substeps), the command applied `delay` samples late."""
    rng = np.random.default_rng(seed)
    k = int(round(duration / h))
    t = np.arange(k + 1) * h + np.concatenate([[0.0], rng.uniform(-jitter, jitter, k)])
    x = np.concatenate([np.asarray(q0, float), np.zeros(2)])
    qs, dqs, cmds, applied = [], [], [], []
    for i in range(k + 1):
        q, dq = x[:2], x[2:]
        cmds.append(KP * (Q_D - q) - KD * dq)  # PD + gravity: no gravity in a horizontal plane
        tau = cmds[max(0, i - delay)]
        qs.append(q.copy()), dqs.append(dq.copy()), applied.append(tau.copy())
        if i == k:
            break
        dt = (t[i + 1] - t[i]) / 10
        for _ in range(10):
            k1 = _accel(x, tau)
            k2 = _accel(x + 0.5 * dt * k1, tau)
            k3 = _accel(x + 0.5 * dt * k2, tau)
            k4 = _accel(x + dt * k3, tau)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t, np.array(qs), np.array(dqs), np.array(cmds), np.array(applied)


def lyapunov(q, dq):
    """V = 1/2 q_dot^T A q_dot + 1/2 e^T Kp e [14.11] along the samples, from the closed-form model."""
    out = []
    for a, b in zip(q, dq):
        c, s = math.cos(a[1]), math.sin(a[1])
        H = np.array([[A1 + 2 * A3 * c + 2 * A4 * s, A2 + A3 * c + A4 * s], [A2 + A3 * c + A4 * s, A2]])
        e = Q_D - a
        out.append(0.5 * b @ H @ b + 0.5 * e @ (KP * e))
    return np.array(out)


def write_bag(path: Path, t, q, dq, cmd, applied, lost=(1.0, 1.08), names=("joint2", "joint1"), reference=None,
              command_as="array", stamp_shift=None) -> Path:
    """The samples as a ROS 2 bag: the broadcaster's joints in `names` order, the commands 30 us after
    their sample (a Float64MultiArray in the robot's order, or with command_as="joint_state" a
    JointState's effort in `names` order, stamped), the messages of the `lost` interval [s] not
    recorded, a /rosout line among them; `reference` (q_d, dq_d), a /reference JointState in `names`
    order 10 us after each sample; `stamp_shift` {sample: ns} moves a sample's header stamp."""
    from mcap_ros2.writer import Writer

    order = [int(n[-1]) - 1 for n in names]
    with open(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        arr = w.register_msgdef("std_msgs/msg/Float64MultiArray", ARRAY)
        log = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for i, ti in enumerate(t):
            if lost[0] <= ti < lost[1]:
                continue
            stamp = EPOCH + int(round(ti * 1e9)) + (stamp_shift or {}).get(i, 0)
            w.write_message("/joint_states", js, {
                "header": {"stamp": {"sec": stamp // 10 ** 9, "nanosec": stamp % 10 ** 9}, "frame_id": "base_link"},
                "name": list(names), "position": q[i][order].tolist(), "velocity": dq[i][order].tolist(),
                "effort": applied[i][order].tolist()}, log_time=stamp + 200_000, publish_time=stamp)
            if command_as == "array":
                w.write_message("/effort_controller/commands", arr, {"layout": {"dim": [], "data_offset": 0},
                                                                      "data": cmd[i].tolist()},
                                log_time=stamp + 30_000, publish_time=stamp + 30_000)
            else:
                sc = stamp + 30_000
                w.write_message("/effort_controller/commands", js, {
                    "header": {"stamp": {"sec": sc // 10 ** 9, "nanosec": sc % 10 ** 9}, "frame_id": ""},
                    "name": list(names), "position": [], "velocity": [], "effort": cmd[i][order].tolist()},
                    log_time=sc + 1000, publish_time=sc)
            if reference is not None:
                sr = stamp + 10_000
                w.write_message("/reference", js, {
                    "header": {"stamp": {"sec": sr // 10 ** 9, "nanosec": sr % 10 ** 9}, "frame_id": ""},
                    "name": list(names), "position": reference[0][i][order].tolist(),
                    "velocity": reference[1][i][order].tolist(), "effort": []}, log_time=sr, publish_time=sr)
            if i == 10:
                w.write_message("/rosout", log, {"data": "controller started"}, log_time=stamp, publish_time=stamp)
        w.finish()
    return path


MAP = {"robot": "planar2",
       "topics": {"joint_states": "/joint_states", "command": "/effort_controller/commands"},
       "joints": ["joint1", "joint2"], "q_d": Q_D.tolist(),
       "claims": {"template": "pd_gravity", "Kp": KP.tolist(), "Kd": KD.tolist()},
       "checks": {"converges": {"eps": 1e-3, "t_settle": 1.5}}}
