"""Simulation studies: scenarios, peak-value tables and ride/handling comparisons."""
