"""Runs: :func:`~.simulate.simulate` (a solver, a recorder and its schedule
(:mod:`.record`), stop rules, checkpoints (:mod:`.checkpoint`), the stepping loop
(:mod:`.loop`), provenance), the :class:`~.result.Run` it returns, the run metrics
defined once (:mod:`.metrics`) and labelled data (:mod:`.labelled`)."""
