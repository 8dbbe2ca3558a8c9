"""The engine: simulations (castor.simulate), linearization and operating-point checks over the
compiled library (castor.native), with the numpy model (castor.oracle) as its second backend; and
the planar model of the closed-form stability limits."""
