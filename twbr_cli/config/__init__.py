"""Input files: a scenario file (:mod:`.scenario`: one study; its cases parsed by their kinds)
and a sweep file (:mod:`.sweep`, with its sampling in :mod:`.sampling`). Everything is read
through the located-YAML layer (:mod:`twbr_cli.schema.located`); the result is a record."""
