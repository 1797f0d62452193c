"""Showing runs: figures, the animation, and the report lines several studies print.

- :mod:`omip.show.figures`: matplotlib figures of a run.
- :mod:`omip.show.animation`: the robot as a moving picture, and runs saved to disk.
- :mod:`omip.show.report`: report text shared by the studies.

It stands on :mod:`omip.run` and below.
"""
