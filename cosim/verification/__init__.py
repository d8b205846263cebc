"""How we know the numbers are right: :mod:`~cosim.verification.reference` (monolithic
reference solutions, FMUs under one CVODE or CasADi), :mod:`~cosim.verification.accuracy`
(accuracy reports against the reference), :mod:`~cosim.verification.stress` (the stress
suite) and :mod:`~cosim.verification.linear` (the split oscillator with an analytic solution)."""
