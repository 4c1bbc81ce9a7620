"""Scoring detectors against the ground truth: detection, latency and false alarms
(:mod:`.scoring`), budgets (:mod:`.budget`), plug-in detectors (:mod:`.plugin`), the
stranding risk's and the force estimate's quality (:mod:`.risk_scoring`,
:mod:`.force_quality`), a collision's visibility per IMU axis (:mod:`.visibility`) and
the score plots (:mod:`.plots`)."""
