"""``paddysim replicate``: the paper's experiment (:mod:`.run`), its figures
(:mod:`.figures`) and its report (:mod:`.report`)."""
