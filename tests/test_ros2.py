"""Our fixed-layout CDR encoder against mcap-ros2-support's decoder."""
import numpy as np
from mcap_ros2._dynamic import generate_dynamic

from mocosim.pipeline.log import ros2


def _decode(schema_name, data):
    return generate_dynamic(schema_name, ros2.SCHEMAS[schema_name])[schema_name](data)


def test_joint_state_template():
    t = ros2.joint_state_template(["a", "bb", "ccc"], (True, False, True), "base")
    m = _decode("sensor_msgs/msg/JointState", t.encode(3_500_000_001, [1.0, 2.0, 3.0], (), [4.0, 5.0, 6.5]))
    assert list(m.name) == ["a", "bb", "ccc"] and m.header.frame_id == "base"
    assert m.header.stamp.sec == 3 and m.header.stamp.nanosec == 500_000_001
    assert list(m.position) == [1.0, 2.0, 3.0] and list(m.velocity) == [] and list(m.effort) == [4.0, 5.0, 6.5]


def test_float64_multiarray_template():
    t = ros2.float64_array_template(["x", "y"], 2)
    m = _decode("std_msgs/msg/Float64MultiArray", t.encode(0, np.array([0.25, -1e300])))
    assert list(m.data) == [0.25, -1e300] and m.layout.dim[0].label == "x,y" and m.layout.dim[0].size == 2
    m = _decode("std_msgs/msg/Float64MultiArray", ros2.float64_array_template(None, 1).encode(0, [7.0]))
    assert list(m.data) == [7.0] and list(m.layout.dim) == []


def test_tf_and_string():
    data = ros2.tf_message(2_000_000_000, [("p", "c", [1, 2, 3], [0, 0, 0.6, 0.8]), ("c", "d", [0, 0, 0], [0, 0, 0, 1])])
    m = _decode("tf2_msgs/msg/TFMessage", data)
    assert len(m.transforms) == 2 and m.transforms[0].child_frame_id == "c"
    assert m.transforms[0].header.frame_id == "p" and m.transforms[0].header.stamp.sec == 2
    assert m.transforms[0].transform.translation.z == 3 and m.transforms[0].transform.rotation.w == 0.8
    assert _decode("std_msgs/msg/String", ros2.string_message("héllo")).data == "héllo"
