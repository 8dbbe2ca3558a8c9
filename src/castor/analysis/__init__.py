"""Stability analysis on top of the model and the FMU: fits, sweeps, plots."""
