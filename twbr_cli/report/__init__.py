"""Presentation only: the study pages (:mod:`.open_loop`, :mod:`.closed_loop`), the sweep page
(:mod:`.sweep`), the index (:mod:`.index`), the figures (:mod:`.figures`) and what they share
(:mod:`.common`: the one jinja environment, filters, stylesheet, versions). Renderers read
records; they compute no physics and write no files."""
