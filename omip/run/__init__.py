"""Running the closed loop: one run, the virtual robot, batches of runs and their metrics.

- :mod:`omip.run.driver`: the compiled step loop.
- :mod:`omip.run.simulation`: one continuous-time run (:func:`omip.simulate`).
- :mod:`omip.run.experiment`: the virtual robot: sensors, ADC, delay, motors.
- :mod:`omip.run.sampled`: any controller, the NMPC included, sample by sample.
- :mod:`omip.run.noise`, :mod:`omip.run.simd`, :mod:`omip.run.batch`: many runs at once.
- :mod:`omip.run.montecarlo`: the Monte Carlo study's definition: its draws and one chunk.
- :mod:`omip.run.metrics`: settling times, peaks and the like of a run.

It stands on :mod:`omip.model` and :mod:`omip.core`.
"""
