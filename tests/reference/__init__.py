"""Numpy oracles of compiled kernels whose numpy form production does not need.

Each is the numpy (or scalar Python) computation a kernel replaced; ``tests/test_kernels.py``
pairs every kernel of the package with its oracle or its production numpy form. The inputs
and calls a pair shares with a kernel's longer test live here too (:mod:`.mpc`, :mod:`.contacts`).
"""
