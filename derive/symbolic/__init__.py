"""Symbolic tools: the exact zero test, truncated series and cheap exact rewrites.

The lowest layer of the generator: it knows nothing about the robot. ``circle`` replaces
sine and cosine by variables on the unit circle, ``radicals`` eliminates square roots,
``exact_zero`` decides whether an expression is identically zero, ``series`` truncates
power series and ``tidy`` rewrites expressions before code generation.
"""
