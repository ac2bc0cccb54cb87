"""Runs: :func:`~.simulate.simulate` (a solver, a recorder, stop rules, checkpoints,
provenance), the :class:`~.simulate.Run` it returns, checkpoints
(:mod:`.checkpoint`) and labelled data (:mod:`.labelled`)."""
