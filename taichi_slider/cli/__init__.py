"""The command line, ``taichi-slider`` (:func:`.main.main`)."""
