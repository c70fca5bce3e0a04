"""LQG compensator of the active HIS: design core (LQR, Kalman, reduction, presets, predictions) and the 1 kHz compensator node."""
