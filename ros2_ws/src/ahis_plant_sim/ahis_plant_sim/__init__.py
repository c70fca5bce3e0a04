"""The emulated active-HIS half-car rig: physical and identified models, actuator, disturbance and sensor chains (core), and the plant, sensor, roll-actuator and rig-bridge nodes."""
