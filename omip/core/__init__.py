"""The floor every other layer stands on: the generated artifacts, the parameters, compiling.

- :mod:`omip.core.artifacts`: finding, verifying and loading ``generated/`` (the manifest, the
  CasADi functions, the C library) and another robot's tree.
- :mod:`omip.core.params`: the robot's parameters and the initial state, checked against the
  manifest's ranges.
- :mod:`omip.core.jit`: compiling CasADi functions and C into shared libraries in the
  verified cache.

Nothing here imports another layer of ``omip``.
"""
