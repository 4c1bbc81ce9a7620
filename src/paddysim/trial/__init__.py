"""One trial: running it (:mod:`.run`), its outcome (:mod:`.outcome`), its result types
(:mod:`.results`), its MCAP file, written and read back (:mod:`.mcap_file`), the provenance
of a profile tuned on trials (:mod:`.provenance`) and the tuning scripts' trial cache
(:mod:`.cache`)."""
