"""What a run means against the paper: the "paper vs this run" rules (:mod:`.paper`), the paper
ledger of claims (:mod:`.ledger`), the errata (:mod:`.errata`) and the path-shape measure of
Fig. 4 (:mod:`.pathshape`). Reads records; renders nothing and writes nothing."""
