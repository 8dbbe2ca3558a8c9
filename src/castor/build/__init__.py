"""Building Castor.fmu and driving it with fmpy."""
