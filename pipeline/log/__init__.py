"""The run log: its contract (log_contract.py), the MCAP recorder and writer, the ROS 2 encoding,
the reader, and the URDF's frames and files."""
