"""The closed loop as expressions: controllers, the parameter layout, the loop, the designs.

- :mod:`omip.model.controllers`: what each controller is (the one registry).
- :mod:`omip.model.layout`: the parameter vector ``P`` and the per-step signals.
- :mod:`omip.model.loop`: the plant, the controllers and the wheels as CasADi expressions.
- :mod:`omip.model.designs`: the LQR gain and the outer loop's gains, from the manifest.
- :mod:`omip.model.integrate`: the fixed-step and adaptive integrators.
- :mod:`omip.model.nmpc`: the constrained NMPC on the generated model.
- :mod:`omip.model.paths`: reference paths for the platform.
- :mod:`omip.model.iosys`: the python-control systems.
- :mod:`omip.model.firmware`: the firmware's control step, called from Python.

It stands on :mod:`omip.core` only.
"""
