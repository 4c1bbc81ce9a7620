"""Spectral analysis: the continuous wavelet transform in the convention of Torrence &
Compo (1998) (:mod:`~detector.spectral.wavelets`), its red-noise significance
(:mod:`~detector.spectral.significance`) and the figures of the wavelet collision analysis
(:mod:`~detector.spectral.figures`).
"""
