"""Collision detector for small paddy-field robots (EKF + wavelet analysis).

This package runs on real robot recordings and on paddysim's synthetic traces alike;
it never imports :mod:`paddysim`.
"""

__version__ = "0.1.0"
