"""Export: the units of a scene as standalone FMUs (FMI 3.0 / 2.0 co-simulation, FMI 2.0 model
exchange) and the scene as an SSP archive (docs/export.md).

:mod:`cosim.export.fmus` builds the FMUs from the CasADi functions of the blocks with the C
templates in ``templates/``; :mod:`cosim.export.model_description` writes their
``modelDescription.xml``.
"""
