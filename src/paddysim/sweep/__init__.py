"""Many trials: the sweep's plan and executors (:mod:`.run`), its manifest
(:mod:`.manifest`) and its stranding table and figure (:mod:`.summary`)."""
