"""The log's contract: what a mocosim MCAP log holds, by name. The recorder writes it, the reader,
the validator, the viewer and `info` read it; nothing else spells these names.

Channels (ROS 2 message types, CDR):
    /joint_states        sensor_msgs/JointState: the plant's q, dq and applied torque
    /reference           sensor_msgs/JointState: q_d, dq_d (joint-space laws)
    /controller/tau      sensor_msgs/JointState: the commanded torque (effort)
    /controller/error    sensor_msgs/JointState: e, de (position, velocity)
    /<unit>/<output>     std_msgs/Float64MultiArray: every other recorded output
    /robot_description   std_msgs/String: the URDF (once)
    /tf_static, /tf      tf2_msgs/TFMessage: the robot's frames
    /timing/<line>       std_msgs/Float64MultiArray [delay_s, lost, compute_s, overrun]: a timed line's draw per sample
                         sent (log time: the send instant)
Metadata records: `mocosim` (written at the start), `versions`, `fmus` (unit -> sha256 of its
FMU), `backends` (unit -> python, native or fmu), `run` (written at the end: status, steps,
t_end_ns, wall_s, reason).
Attachments: the scenario as run, the resolved parameters, the URDF, each role's robot model.
"""
from __future__ import annotations

FORMAT = "1"

JOINT_STATES = "/joint_states"
REFERENCE = "/reference"
CONTROLLER_TAU = "/controller/tau"
CONTROLLER_ERROR = "/controller/error"
ROBOT_DESCRIPTION = "/robot_description"
PASSIVE_INPUT = "/claims/passive_input"     # a declared passive block's input and output (the generic form)
PASSIVE_OUTPUT = "/claims/passive_output"
TF = "/tf"
TF_STATIC = "/tf_static"
TIMING = "/timing"  # /timing/<line>: a timed line's draw per sample sent (Float64MultiArray: TIMING_FIELDS)
TIMING_FIELDS = ("delay_s", "lost", "compute_s", "overrun")  # the delay includes the sender's compute time
ROSOUT = "/rosout"  # the FMUs' log messages (rcl_interfaces/msg/Log: level, unit as name, category as function)
STRING_TOPICS = (TF, TF_STATIC, ROBOT_DESCRIPTION)


def unit_topic(unit: str, output: str) -> str:
    """The channel of a recorded unit output (e.g. /controller/chi_hat, /trajectory/X_d)."""
    return f"/{unit}/{output}"


# metadata records
RUN_INFO = "mocosim"   # scenario_name, law, robot, seed, period_ns, duration_ns, form, scenario_sha256,
                       # scenario_file, resumed_from_ns, overrides, format, latency_actuator_ns and
                       # latency_sensor_ns (the high-level loop's resolved latencies; '' in the generic form),
                       # controller_period_ns (the claiming controller's period: its torque's hold)
VERSIONS = "versions"
FMUS = "fmus"
BACKENDS = "backends"  # unit -> python (a pythonfmu FMU of a Block), native (its C++ twin) or fmu (any other)
RUN_END = "run"        # status, steps, t_end_ns, wall_s, reason, unit, variable

# the numbers among them: record -> key -> type (the reader refuses a log where one does not parse)
NUMERIC = {RUN_INFO: {"period_ns": int, "duration_ns": int, "resumed_from_ns": int, "latency_actuator_ns": int,
                      "latency_sensor_ns": int, "controller_period_ns": int},
           RUN_END: {"steps": int, "t_end_ns": int, "wall_s": float}}
# '' for: not resumed, the generic form
MAY_BE_EMPTY = ("resumed_from_ns", "latency_actuator_ns", "latency_sensor_ns", "controller_period_ns")

# attachments
SCENARIO = "scenario.yaml"
PARAMETERS = "resolved_parameters.json"
URDF = "robot.urdf"
CLAIMS = "claims.json"   # the generic form's declared claims (pipeline/validation/templates.py) and where
                         # the validator reads them; a foreign log's map makes the same


def backend_of(model_identifier: str, fmi_version: str = "2.0") -> str:
    """What a unit ran as, from its FMU's model identifier (mocosim names its own FMUs) and FMI version."""
    if model_identifier.startswith("mocosim_native_"):
        return "native-fmi3" if str(fmi_version).startswith("3") else "native"
    return "python" if model_identifier.startswith("mocosim_") else "fmu"


def model_attachment(role: str) -> str:
    """The robot model a role ran with (plant: the truth; controller: its belief)."""
    return f"{role}_model.json"
