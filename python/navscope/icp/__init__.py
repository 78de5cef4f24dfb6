"""The scan matcher's face in Python: its parameters (params, from the Rust core's table) and match / odometry (matching)."""
