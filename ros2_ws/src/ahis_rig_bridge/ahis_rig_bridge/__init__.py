"""Real-rig bridge: the serial link to the rig microcontroller."""
