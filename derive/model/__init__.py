"""The mechanics: symbols, free-body diagrams, the planar and 3-D models, wheels, sensor.

Built from first principles only (free-body diagrams, kinematics, energy); the paper's
printed equations are never read here. Depends on :mod:`derive.symbolic` alone.
"""
