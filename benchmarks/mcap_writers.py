"""Per-message cost of the `mcap` package's Writer against ours (pipeline/log/mcap_writer.py), on the
same 20,000 JointState messages of 7 joints, back to back:  python benchmarks/mcap_writers.py"""
from __future__ import annotations

import io
import time

import numpy as np
from mcap.writer import CompressionType, Writer

from mocosim.pipeline.log import ros2
from mocosim.pipeline.log.mcap_writer import McapWriter

N = 20_000


def main():
    template = ros2.joint_state_template([f"j{i}" for i in range(7)], (True, True, True))
    q = np.random.default_rng(0).random(7)
    theirs = Writer(io.BytesIO(), chunk_size=32 * 1024, compression=CompressionType.ZSTD)
    theirs.start(profile="ros2", library="bench")
    cid = theirs.register_channel("/j", "cdr", theirs.register_schema(
        "sensor_msgs/msg/JointState", "ros2msg", ros2.SCHEMAS["sensor_msgs/msg/JointState"].encode()))
    t = time.perf_counter()
    for k in range(N):
        theirs.add_message(cid, log_time=k, publish_time=k, data=bytes(template.encode(k, q, q, q)))
    a = (time.perf_counter() - t) / N
    theirs.finish()
    ours = McapWriter(io.BytesIO(), compression="zstd")  # the same compression as theirs
    oid = ours.register_channel("/j", "cdr", ours.register_schema(
        "sensor_msgs/msg/JointState", "ros2msg", ros2.SCHEMAS["sensor_msgs/msg/JointState"].encode()))
    rec = ros2.record_template(ours.message_prefix(oid, len(template.buf)), template)
    t = time.perf_counter()
    for k in range(N):
        ours.add_record(oid, k, rec.encode(k, q, q, q))
    b = (time.perf_counter() - t) / N
    ours.finish()
    print(f"mcap.Writer {a * 1e6:.1f} us/message, ours {b * 1e6:.1f} us/message (encoding included): "
          f"{a / b:.1f}x")


if __name__ == "__main__":
    main()
