"""The physics of a trial: parameters, the MuJoCo scene and ridge, water forces, the
simulator and its sensor models (IMU, wheel encoders and currents), rendering.

The lowest layer: it imports nothing of :mod:`paddysim.trial`, :mod:`paddysim.sweep`,
:mod:`paddysim.evaluation` or :mod:`paddysim.envs` (``tests/test_import_graph.py``).
"""
