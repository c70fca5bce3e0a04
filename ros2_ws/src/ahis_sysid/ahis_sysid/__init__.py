"""Experiments and identification: the sine-sweep manager, rosbag2-compatible MCAP recorder, and offline Fourier identification from bags."""
