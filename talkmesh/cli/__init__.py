"""The ``talkmesh`` command: ``talkmesh animate`` turns one more recorded line into its animation, from a finished
run's model, without the workflow (:mod:`talkmesh.cli.animate` does the work, :mod:`talkmesh.cli.main` reads the
command line). The top layer: it may import every package, and none imports it."""
