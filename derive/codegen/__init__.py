"""Code generation: SymPy to CasADi and C, the trig kernel, the C library, golden vectors.

Reads the model and the controllers; never the verification. ``generate`` (one layer up)
runs both and writes ``generated/``.
"""
