"""Post-processing of CasADi's FMI 3.0 model-exchange export, for importers other than FMPy.

Applied by :func:`cosim.assembly.build.build` between ``export_fmu`` and ``compile_fmu`` (each
step has a test in ``tests/unit/test_export_fixes.py``):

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
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from cosim.errors import BuildError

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
