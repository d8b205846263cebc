"""The finite-size magnetics in map mode (B-spline maps, a CasADi function) as an exported FMU."""

from __future__ import annotations

import math
from pathlib import Path

import fmpy
import fmpy.validation
import numpy as np
import pytest
from cosim_models import MU0
from fmpy.fmi2 import FMU2Slave

from cosim.config import params
from cosim.errors import CosimError
from cosim.export import fmus
from cosim.units import finite as fb
from cosim.units import finite_map as fm

K, C = 2e4, 20.0  # contact stiffness [N/m] and damping [N·s/m]


@pytest.fixture(scope="module")
def parts() -> tuple[list[fb.Element], dict[str, object]]:
    psets = {
        "coil": params.load("paper_coil", "coil"),
        "target": params.load("n52_d10h5", "permanent_magnet"),
    }
    elements = fb.scene_elements(psets, ["coil", "target"])
    geometry = fb.geometry_from_parameter_sets(
        psets, ["coil", "target"], loops=8
    )  # fewer loops: a faster map
    return elements, geometry


def _inputs(unit: fb.Unit, d: float, theta: float, tilt: float) -> np.ndarray:
    m_mag = 1.0 / MU0 * math.pi * 0.005**2 * 0.005
    values = {
        "coil_axis": np.array([0.0, 0.0, 1.0]),
        "coil_moment": np.array([1.1]),
        "coil_current": np.array([0.41]),
        "target_position": d * np.array([math.sin(theta) * 0.6, math.sin(theta) * 0.8, math.cos(theta)]),
        "target_axis": np.array([math.sin(tilt), 0.0, math.cos(tilt)]),
        "target_moment": np.array([m_mag]),
        "target_velocity": np.array([0.0, 0.0, -0.1]),
    }
    u = np.zeros(unit.n_inputs)
    for name, port in unit.inputs.items():
        u[port.slice] = values.get(name, 0.0)
    return u


def test_map_mode_fmu_equals_the_native_unit(parts: tuple, tmp_path: Path) -> None:
    elements, geometry = parts
    box = fm.MapBox((0.0, 0.2, -0.1, -0.3), (0.006, 0.7, 0.4, 0.1), (6, 5, 4, 4), (10, 8, 8))
    s, t = fb.roles("coil", "target", geometry)
    pmap = fm.build_map(geometry[s], geometry[t], box, validation_points=20, seed=1)
    unit = fb.finite_unit("magnetics", elements, K, C, geometry, maps={(s, t): pmap})
    path, _ = fmus.export_block(fmus.from_casadi_unit("magnetics", unit), "cs2", 0.1, 5e-4)
    assert fmpy.validation.validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=fmpy.extract(str(path), str(tmp_path / "m")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="m",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    ins = [vr[n] for p in unit.inputs.values() for n in p.names]
    outs = [vr[n] for p in unit.outputs_.values() for n in p.names]
    for d, theta, tilt in ((0.03, 0.4, 0.1), (0.022, 0.3, -0.05)):  # inside the map's box
        u = _inputs(unit, d, theta, tilt)
        fmu.setReal(ins, list(u))
        unit.set_inputs(u)
        y_native = unit.outputs()
        np.testing.assert_allclose(
            fmu.getReal(outs), y_native, rtol=1e-12, atol=1e-12 * np.max(np.abs(y_native))
        )
    fmu.terminate()
    fmu.freeInstance()


def test_direct_mode_is_refused_in_one_line(parts: tuple) -> None:
    elements, geometry = parts
    direct = fb.finite_unit("magnetics", elements, K, C, geometry)

    class _Assembly:  # what unit_block reads of an assembly
        blocks: dict = {}
        fixed_inputs: dict = {}

    with pytest.raises(CosimError, match="cannot be exported as an FMU"):
        fmus.unit_block(_Assembly(), direct)  # type: ignore[arg-type]
