"""Building the FMUs: Castor.fmu, Chassis.fmu and Vehicle.fmu (pythonfmu, with the patched export
layer) and CastorNative.fmu (C), their model descriptions and measured dependencies."""
