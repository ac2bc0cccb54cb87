"""The Taichi engine: fields and stepping strategies (:mod:`.engine`), the passes of
each integrator and the shared stick/slip rule (:mod:`.passes`), and the runtime's
start (:mod:`.runtime`)."""
