"""The boost-then-hold current driver of a scheduled design, as an FMI 2.0 co-simulation FMU
(docs/design.md, "Current schedule").

The coil part takes a fixed voltage, a fixed current set-point or a connected voltage
(``drive = "connected"``, docs/scenes.md); it has no time-varying set-point of its own.  A
designed boost-then-hold schedule therefore runs as a connected driver: an ``fmu`` part (this
FMU) reads the winding resistance R(T) of the coil (its ``resistance`` output) and sets

    voltage = clamp(i_ref(t) R(T), -voltage_max, voltage_max),
    i_ref(t) = current_boost for t < boost_time, then linearly down to current_hold over
               ramp_time, and current_hold from then on,

so the current follows the schedule within the coil's electrical time constant L/R(T) (a
resistance-compensated voltage drive, like the current driver of docs/physics.md without its
feedback term).  The ramp unloads the contact slowly: a step from the boost to the hold
current releases the contact spring's energy at once and throws the tip off the target (measured:
the tip of a 32 g coil left a 0.5 mm-compressed contact 5 ms after a 3 A -> 0.63 A step and did
not come back, although the hold current holds it statically).  The FMU is built from its C source (:data:`C_SOURCE`) with the C compiler
(``$CC``, default ``gcc``) against FMPy's FMI 2.0 headers, once per content hash, next to the
design's scene (a build product, not a committed binary).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from cosim.errors import BuildError

NAME = "design_driver"
VARIABLES = (  # name, causality, unit, start, description (value reference = index)
    ("resistance", "input", "Ohm", 25.0, "winding resistance R(T) of the driven coil"),
    ("voltage", "output", "V", None, "coil voltage clamp(i_ref(t) R, -voltage_max, voltage_max)"),
    ("current_boost", "parameter", "A", 0.5, "current set-point before boost_time"),
    ("current_hold", "parameter", "A", 0.1, "current set-point from boost_time on"),
    ("boost_time", "parameter", "s", 0.1, "end of the boost"),
    ("ramp_time", "parameter", "s", 0.02, "duration of the linear ramp from the boost to the hold current"),
    ("voltage_max", "parameter", "V", 12.0, "supply voltage (ceiling of the driver)"),
)

C_SOURCE = r"""/* Boost-then-hold current driver of cosim design (cosim/design/driver.py), FMI 2.0 co-simulation.
 *
 *   voltage = clamp(i_ref(t) * resistance, -voltage_max, voltage_max)
 *   i_ref(t) = current_boost for t < boost_time, a linear ramp to current_hold over ramp_time,
 *              current_hold from then on
 *
 * The output follows its input directly (direct feedthrough); doStep only advances the time.
 * The FMU state is a copy of the instance, so the master can roll it back.
 */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { VR_R = 0, VR_V = 1, VR_IB = 2, VR_IH = 3, VR_TB = 4, VR_TR = 5, VR_VMAX = 6, NVR = 7 };

typedef struct {
    double r[NVR];
    double time;
} Instance;

static void compute(Instance *c) {
    double eps = 1e-9 * (c->r[VR_TB] > 1.0 ? c->r[VR_TB] : 1.0);
    double t = c->time - c->r[VR_TB], i_ref;
    if (t + eps < 0.0) i_ref = c->r[VR_IB];
    else if (t + eps < c->r[VR_TR]) i_ref = c->r[VR_IB] + (c->r[VR_IH] - c->r[VR_IB]) * t / c->r[VR_TR];
    else i_ref = c->r[VR_IH];
    double v = i_ref * c->r[VR_R];
    if (v > c->r[VR_VMAX]) v = c->r[VR_VMAX];
    if (v < -c->r[VR_VMAX]) v = -c->r[VR_VMAX];
    c->r[VR_V] = v;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->r[VR_R] = 25.0;
    c->r[VR_IB] = 0.5;
    c->r[VR_IH] = 0.1;
    c->r[VR_TB] = 0.1;
    c->r[VR_TR] = 0.02;
    c->r[VR_VMAX] = 12.0;
    compute(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1) {
    ((Instance *)c)->time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { compute((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *m = (Instance *)c;
    compute(m);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR) return fmi2Error;
        value[i] = m->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR || vr[i] == VR_V) return fmi2Error;
        m->r[vr[i]] = value[i];
    }
    compute(m);
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *copy = *state ? (Instance *)*state : (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi2Error;
    memcpy(copy, c, sizeof(Instance));
    *state = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    memcpy(c, state, sizeof(Instance));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *m = (Instance *)c;
    m->time = t + h;
    compute(m);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Error;
    *v = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Error;
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Error; }
"""

UNIT_XML = {
    "Ohm": '<BaseUnit kg="1" m="2" s="-3" A="-2"/>',
    "V": '<BaseUnit kg="1" m="2" s="-3" A="-1"/>',
    "A": '<BaseUnit A="1"/>',
    "s": '<BaseUnit s="1"/>',
}


def model_description(guid: str) -> str:
    """The FMU's modelDescription.xml (FMI 2.0, co-simulation)."""
    rows: list[str] = []
    for name, causality, unit, start, doc in VARIABLES:
        vr = len(rows)
        if causality == "output":
            head = 'causality="output" variability="continuous" initial="calculated"'
            real = f'<Real unit="{unit}"/>'
        elif causality == "input":
            head = 'causality="input" variability="continuous"'
            real = f'<Real unit="{unit}" start="{start!r}"/>'
        else:
            head = 'causality="parameter" variability="tunable" initial="exact"'
            real = f'<Real unit="{unit}" start="{start!r}"/>'
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" {head} description="{doc}">\n'
            f"      {real}\n    </ScalarVariable>"
        )
    units = "\n".join(f'    <Unit name="{u}">{b}</Unit>' for u, b in UNIT_XML.items())
    deps = " ".join(str(k + 1) for k, v in enumerate(VARIABLES) if v[1] != "output")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{NAME}" guid="{guid}"
    description="Boost-then-hold current driver: voltage = clamp(i_ref(t) R, -voltage_max, voltage_max)"
    generationTool="cosim design (cosim/design/driver.py)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{NAME}" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <UnitDefinitions>
{units}
  </UnitDefinitions>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="{deps}"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _platform() -> tuple[str, str]:
    if sys.platform.startswith("linux"):
        return "linux64", ".so"
    if sys.platform == "darwin":
        return "darwin64", ".dylib"
    raise BuildError(f"design driver FMU: no FMI 2.0 binary layout for platform {sys.platform}")


def build(out_dir: Path) -> Path:
    """``out_dir/design_driver.fmu``, compiled unless an FMU of the same source is there already."""
    import fmpy

    digest = hashlib.sha256(C_SOURCE.encode() + model_description("").encode()).hexdigest()
    guid = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"
    target = out_dir / f"{NAME}.fmu"
    if target.exists():
        try:
            with zipfile.ZipFile(target) as z:
                if guid in z.read("modelDescription.xml").decode():
                    return target
        except (OSError, KeyError, zipfile.BadZipFile):
            pass
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"design driver FMU: C compiler '{cc}' not found (install gcc or set CC)")
    folder, suffix = _platform()
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    with tempfile.TemporaryDirectory() as tmp:
        src, lib = Path(tmp) / f"{NAME}.c", Path(tmp) / f"{NAME}{suffix}"
        src.write_text(C_SOURCE)
        cmd = [cc, "-shared", "-fPIC", "-O2", f"-I{include}", str(src), "-o", str(lib)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["no message"])[0]
            raise BuildError(f"design driver FMU: compiling {NAME}.c failed: {first}")
        partial = Path(tmp) / f"{NAME}.fmu"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", model_description(guid))
            z.write(lib, f"binaries/{folder}/{NAME}{suffix}")
            z.writestr(f"sources/{NAME}.c", C_SOURCE)
        shutil.copyfile(partial, target)
    return target


RAMP_TIME = 0.02
"""Ramp [s] from the boost to the hold current: about 15 periods sqrt(m/k) of a 40 g tip on the
guidance scene's 2e4 N/m contact (1.4 ms), so the contact unloads quasi-statically.  The design's
thermal constraint counts the ramp at the boost current (an upper bound)."""


def scene_parts(
    coil: str, current_boost: float, current_hold: float, boost_time: float, supply: float
) -> tuple[dict[str, object], list[dict[str, str]]]:
    """The driver's ``fmu`` part table and its two connections (coil resistance in, voltage out)."""

    def q(value: float, unit: str) -> dict[str, object]:
        return {"value": float(value), "unit": unit}

    part: dict[str, object] = {
        "type": "fmu",
        "path": f"{NAME}.fmu",
        "interface": "co-simulation",
        "parameters": {
            "current_boost": q(current_boost, "A"),
            "current_hold": q(current_hold, "A"),
            "boost_time": q(boost_time, "s"),
            "ramp_time": q(RAMP_TIME, "s"),
            "voltage_max": q(supply, "V"),
        },
    }
    connections = [
        {"from": f"{coil}.resistance", "to": "driver.resistance"},
        {"from": "driver.voltage", "to": f"{coil}.voltage"},
    ]
    return part, connections
