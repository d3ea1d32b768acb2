"""The only layer that writes files: ``twbr run`` (:mod:`.scenario`), ``twbr reproduce-paper``
(:mod:`.paper`), ``twbr sweep`` (:mod:`.sweep` on the :mod:`.executor`), all through the one
atomic-write policy of :mod:`.files`. Progress reaches the CLI through callbacks."""
