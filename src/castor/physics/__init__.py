"""Physics of the 3D castor in numpy and scipy: the variable catalogue, the model, the test oracle of the
compiled library (castor.native) that the simulations and both FMUs run."""
