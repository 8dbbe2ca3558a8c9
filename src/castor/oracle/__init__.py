"""The model in numpy, the test oracle of the compiled library that the simulations and both FMUs
run: the symbolic derivation and its generated terms, the dynamics, the coordinate partition
(manifold) and the tyre. The engine (castor.physics) also reads its bookkeeping (state layout,
partition); it imports only castor.spec."""
