"""omip's generator: SymPy derivation, verification and code generation, in layers.

From the bottom up: :mod:`derive.symbolic` (the exact zero test and its helpers),
:mod:`derive.model` (the mechanics), :mod:`derive.control` (the controllers),
:mod:`derive.verify` (the paper's printed equations against the derivation) and
:mod:`derive.codegen` (CasADi functions, C library, golden vectors), with
:mod:`derive.generate` and the command line on top. A module imports only from its own
layer and the layers below it (``tests/derive/test_layers.py``).
"""
