"""Compiled kernels of the control step (numba), split by what they compute.

``rotation``: the SO(3) logarithm; ``assembly``: a whole stack's rows, its
levels' objectives and the equality-first closed form, in one call. Each is
checked against a numpy or Pinocchio reference (``tests/test_fast_path.py``).
The small-matrix kernels they build on are in :mod:`wbc._kernels`.
"""
