"""Results beside the co-simulation: :mod:`~cosim.analysis.analyses` (the funnel and
thin-object analysis scenes), :mod:`~cosim.analysis.outcomes` (claim against result, from the
part types' outcome hooks), :mod:`~cosim.analysis.calibrate` (the lateral-stiffness calibration)
and :mod:`~cosim.analysis.magnetics_compare` (dipole against finite-size magnets)."""
