"""Pure cores of the emulated rig (no rclpy): parameters, physical models (RIG.md §3-5),
identified twin (§8), actuator / disturbance / sensor chains, excitation profiles,
exact discretisation and the stepping emulator."""
