"""The solvers of a scene, behind one contract (:mod:`.protocol`) and one constructor
(:func:`.registry.make_engine`): the Taichi engine (:mod:`.taichi`), the event-driven
exact solver (:mod:`.exact`) and the numpy oracle (:mod:`.reference`)."""
