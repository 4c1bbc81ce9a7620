"""Scoring detectors against the ground truth: matching, detection rate, latency and false
alarms (:mod:`.metrics`), the pass/fail rule (:mod:`.limits`), detectors run on trial files
(:mod:`.runs`), budgets (:mod:`.budget`), plug-in detectors (:mod:`.plugin`), the
stranding risk's and the force estimate's quality (:mod:`.risk_scoring`,
:mod:`.force_quality`), a collision's visibility per IMU axis (:mod:`.visibility`) and
the score plots (:mod:`.plots`)."""
