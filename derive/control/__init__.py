"""The controllers, derived on the model: feedback linearization, backstepping, closed loop.

Also the platform's drift under the paper's loop. Depends on :mod:`derive.model` and
:mod:`derive.symbolic`.
"""
