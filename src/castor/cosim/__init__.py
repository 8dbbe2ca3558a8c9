"""Co-simulation: the vehicle systems and their SSP files (systems) and the masters that run them
through fmpy (masters)."""
