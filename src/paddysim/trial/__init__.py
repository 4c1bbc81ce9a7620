"""One trial: its configuration built one way (:mod:`.config`), running it (:mod:`.run`),
its outcome (:mod:`.outcome`), its result types (:mod:`.results`), its one record from a
run, a file or the cache (:mod:`.record`), its MCAP file, written and read back
(:mod:`.mcap_file`), the provenance of a profile tuned on trials (:mod:`.provenance`) and
the studies' trial cache (:mod:`.cache`)."""
