"""Studies: the paper's claims, Section 5, comparisons, robustness, sweeps, tracking, fits.

- :mod:`omip.studies.claims`: the paper's claims, each with its verdict from a run.
- :mod:`omip.studies.reproduction`: Section 5 again (:func:`omip.reproduce`).
- :mod:`omip.studies.comparison`: the controllers side by side (:func:`omip.compare`).
- :mod:`omip.studies.robustness`: Monte Carlo, region of attraction, disk margins.
- :mod:`omip.studies.sweeps`: grids of runs on this machine or a Dask cluster.
- :mod:`omip.studies.tracking`: following a path (:func:`omip.track`).
- :mod:`omip.studies.identify`: the robot's parameters from its logs (:func:`omip.identify`).

The top of the runtime; only the command line (:mod:`omip.cli`) stands above it.
"""
