"""The contract between Python and C, the bottom layer: the variable catalogue (every name, unit,
range and default), the parameter record, the inputs, the presets, the saved state's schema and
the error types. It imports nothing else of castor (tests/test_layers.py); the C layout is
generated from it (castor.native.layout)."""
