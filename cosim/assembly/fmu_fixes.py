"""Post-processing of CasADi's FMI 3.0 model-exchange export, for importers other than FMPy.

Applied by :func:`cosim.assembly.build.build` between ``export_fmu`` and ``compile_fmu`` (steps 1-3
have a test each in ``tests/unit/test_export_fixes.py``, step 4 in ``tests/unit/test_fmu_speed.py``):

1. **Value references are checked.**  CasADi's ``fmi3GetFloat64`` / ``fmi3SetFloat64`` /
   ``fmi3GetDirectionalDerivative`` / ``fmi3GetAdjointDerivative`` index ``var_offset[vr]``
   for any ``vr``: an unknown one read out of bounds (the Reference FMUs' ``fmusim`` crashed).
   Every one of them now returns ``fmi3Error`` when a value reference is not below ``N_VAR``.
2. **``time`` is readable.**  CasADi gives the independent variable the value reference
   4294967295 (``(unsigned)-1``), outside the variable table.  It becomes 0, the slot CasADi
   reserves for time in its memory, and ``fmi3GetFloat64`` returns the current time there
   (FMI 3.0 §2.2.10: the independent variable can be read); setting it is an error.
3. **Not-implemented functions say ``fmi3Error``, not ``fmi3Fatal``.**  The getters of types the
   FMU has no variables of accept an empty request (``fmi3OK``) and fail otherwise with
   ``fmi3Error``; ``fmi3Fatal`` would tell the importer the instance is unusable.
4. **The model is compiled optimised.**  CasADi's shell compiler calls ``gcc -fPIC -c`` without an
   optimisation level, so the generated code ran at ``-O0``: 16 µs of the finger's (8 segments)
   ``fmi3SetContinuousStates`` + ``fmi3GetContinuousStateDerivatives``, against 2.9 µs at ``-O2``
   (docs/performance.md, "The finger FMU's right-hand side").  The FMU is compiled with
   :data:`COMPILER_FLAGS`: ``-O2``; ``-ffp-contract=off``, so that no compiler fuses a multiply
   and an add into one FMA (which rounds once instead of twice: other numbers on machines with
   FMA instructions); ``-fno-semantic-interposition``, so that CasADi's helper functions
   (``casadi_copy``, ``casadi_dot``: global symbols of a shared library) can be inlined.  None of
   these changes a result: no ``-ffast-math``, IEEE double arithmetic in the program's order
   (bit-identical outputs and derivatives, a test).  The directional derivatives (``fwd1_*``,
   ``adj1_*``, two thirds of the generated code, used only by ``fmi3GetDirectionalDerivative`` and
   ``fmi3GetAdjointDerivative``) stay at ``-O0`` (:func:`patch_model_code`: ``#pragma GCC
   optimize``): at ``-O2`` they would more than treble gcc's time (16 segments: 3.6×).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from cosim.errors import BuildError

COMPILER_FLAGS = ("-O2", "-ffp-contract=off", "-fno-semantic-interposition")
"""gcc flags of the FMU's model code and wrapper (step 4)."""
DERIVATIVES_OPTIMIZE = "O0"
"""Optimisation level of the directional derivatives' code (step 4): gcc's default, as before."""
TIME_VR_CASADI = "4294967295"
TIME_VR = "0"
_HELPER = """
/* cosim post-processing (cosim/assembly/fmu_fixes.py): checked value references, readable time */
static int cosim_bad_vr(const fmi3ValueReference* vr, size_t n) {
  size_t k;
  for (k = 0; k < n; ++k)
    if (vr[k] >= N_VAR) return 1;
  return 0;
}
"""
_CHECKS = {
    "fmi3SetFloat64(": (
        "  if (cosim_bad_vr(valueReferences, nValueReferences)) return fmi3Error;\n"
        "  for (i = 0; i < nValueReferences; ++i)\n"
        "    if (valueReferences[i] == 0) return fmi3Error;  /* time cannot be set */\n"
    ),
    "fmi3GetFloat64(": "  if (cosim_bad_vr(valueReferences, nValueReferences)) return fmi3Error;\n  m->v[0] = m->t;\n",
    "fmi3GetDirectionalDerivative(": (
        "  if (cosim_bad_vr(unknowns, nUnknowns) || cosim_bad_vr(knowns, nKnowns)) return fmi3Error;\n"
    ),
    "fmi3GetAdjointDerivative(": (
        "  if (cosim_bad_vr(unknowns, nUnknowns) || cosim_bad_vr(knowns, nKnowns)) return fmi3Error;\n"
    ),
}
_CAST = "  m = (casadi_fmi_memory*)instance;\n"
_NOT_IMPLEMENTED = re.compile(r"  // Type not implemented\n  return fmi3Fatal;")
_FATAL_STUB = re.compile(r"  // Not implemented\n  return fmi3Fatal;")


def patch_wrapper(path: Path) -> None:
    """Steps 1-3 on CasADi's ``<model>_wrap.c`` at ``path`` (in place)."""
    text = path.read_text()
    anchor = "} casadi_fmi_memory;\n"
    if anchor not in text:
        raise BuildError(f"{path.name}: unexpected CasADi FMU wrapper (no casadi_fmi_memory)")
    text = text.replace(anchor, anchor + _HELPER, 1)
    for signature, check in _CHECKS.items():
        start = text.find(f"fmi3Status {signature}")
        cast = text.find(_CAST, start)
        if start < 0 or cast < 0:
            raise BuildError(f"{path.name}: unexpected CasADi FMU wrapper ({signature[:-1]} not found)")
        at = cast + len(_CAST)
        text = text[:at] + check + text[at:]
    text = _NOT_IMPLEMENTED.sub("  return nValueReferences == 0 ? fmi3OK : fmi3Error;", text)
    text = _FATAL_STUB.sub("  return fmi3Error;", text)
    path.write_text(text)


def patch_time_reference(root: ET.Element) -> None:
    """Step 2 in ``modelDescription.xml``: ``time`` gets value reference 0."""
    for el in root.iter():
        if el.get("valueReference") == TIME_VR_CASADI:
            el.set("valueReference", TIME_VR)
        if el.get("valueReference") == TIME_VR and el.get("causality") != "independent":
            raise BuildError(f"value reference 0 is taken by '{el.get('name')}'; time cannot use it")


def patch_model_code(path: Path, name: str) -> None:
    """Step 4 on CasADi's ``<name>.c`` at ``path`` (in place): the directional derivatives, which
    follow the model function ``<name>`` and its API (ending with ``<name>_work_bytes``), are
    compiled at :data:`DERIVATIVES_OPTIMIZE` (``#pragma GCC optimize``, restored before the end)."""
    text = path.read_text()
    anchor = text.find(f"CASADI_SYMBOL_EXPORT int {name}_work_bytes(")
    start = text.find("\n}\n", anchor) + 3 if anchor >= 0 else -1
    end = text.rfind("#ifdef __cplusplus")
    if anchor < 0 or end < start or "fwd1_" not in text[start:end]:
        raise BuildError(
            f"{path.name}: unexpected CasADi model code (no {name}_work_bytes before the derivatives)"
        )
    push = (
        "\n/* cosim post-processing (cosim/assembly/fmu_fixes.py): derivatives at gcc's default level */\n"
        f'#pragma GCC push_options\n#pragma GCC optimize ("{DERIVATIVES_OPTIMIZE}")\n'
    )
    text = text[:start] + push + text[start:end] + "#pragma GCC pop_options\n\n" + text[end:]
    path.write_text(text)
