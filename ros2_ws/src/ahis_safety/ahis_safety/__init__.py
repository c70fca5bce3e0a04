"""Rig safety: limit monitoring, trips, watchdogs and diagnostics."""
