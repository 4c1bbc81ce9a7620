"""What follows a detection: the stranding risk ``p_stranded``
(:mod:`~detector.assessment.risk`), the stranded-now rule
(:mod:`~detector.assessment.stranded`) and the one assessment step that composes them with
a detector, offline and online (:mod:`~detector.assessment.step`).
"""
