"""Data files validated on load: parameter sets (:mod:`~cosim.config.params`) and scenes
(:mod:`~cosim.config.scene`, with ``--set`` overrides), checked against the schemas the part
types declare (:mod:`cosim.parts`)."""
