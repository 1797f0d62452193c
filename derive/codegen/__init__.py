"""Code generation: SymPy to CasADi and C, the trig kernel, the C library, golden vectors.

Also the period in fixed point, for microcontrollers (:mod:`derive.codegen.fixed_point`).

Reads the model and the controllers; never the verification. ``generate`` (one layer up)
runs both and writes ``generated/``.
"""
