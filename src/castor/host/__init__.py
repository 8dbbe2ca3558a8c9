"""Hosting an FMU through fmpy: CastorFMU (one instance, many runs), the run result and its errors."""
