"""From a validated scene to a dataset: :mod:`~cosim.assembly.builder` (scene -> units and
connections, :func:`~cosim.assembly.builder.simulate`), :mod:`~cosim.assembly.build` (FMU
export, compilation, content-addressed cache, validation), :mod:`~cosim.assembly.results`
(the dataset contract, HDF5 I/O) and :mod:`~cosim.assembly.plotting`."""
