"""Physics of the 3D castor (numpy and scipy only): the package that Castor.fmu carries."""
