"""The flow-dependent pARD-RSC model (seed eqs. 44-47).

``dA/dt = 2 (Mz - 0.5) dA/dt|_e + 2 (1 - Mz) dA/dt|_s`` with Mz the
Manas-Zloczower number clipped below at 0.5: pure shear (Mz = 0.5) gives the
shear branch, pure elongation (Mz = 1) the elongation branch, linear in
between. Both branches are pARD-RSC; the elongation branch defaults to
``D = (1, 1, 1)``, ``kappa = 1`` (Folgar-Tucker, as in the seed paper).

Branch parameters (dicts): ``CI`` (-), ``kappa`` (-, in (0, 1]) and either
``omega`` (D = (1, omega, 1 - omega)) or ``D1``, ``D2``, ``D3``. A material
preset's sets come from :func:`moldfiber.io.materials.orientation_sets`.

Reference: Sharma et al., J. Compos. Sci. 2020, 4, 96, doi:10.3390/jcs4030096.
"""

import numpy as np

from moldfiber.physics.models import C_PRINCIPAL, DIFF_ARD, check_names, pack_branch, shape_factor

NAME = "flow_dependent"
PARAMS = ("xi", "aspect_ratio", "shear", "elongation")
BRANCH_KEYS = ("CI", "kappa", "omega", "D1", "D2", "D3")
_DEFAULTS = {"shear": {}, "elongation": {"kappa": 1.0, "D1": 1.0, "D2": 1.0, "D3": 1.0}}


def _branch_row(name, given, xi, where):
    if not isinstance(given, dict):
        raise ValueError(f"{where}: {name} parameters must be a dict, got {type(given).__name__}")
    w = f"{where}, {name} branch"
    check_names(given, BRANCH_KEYS, w)
    values = dict(_DEFAULTS[name])
    if "omega" in given:
        if any(k in given for k in ("D1", "D2", "D3")):
            raise ValueError(f"{w}: give either omega or D1, D2, D3, not both")
        for k in ("D1", "D2", "D3"):
            values.pop(k, None)
    values.update(given)
    missing = [k for k in ("CI", "kappa") if k not in values]
    if "omega" not in values and not all(k in values for k in ("D1", "D2", "D3")):
        missing.append("omega (or D1, D2, D3)")
    if missing:
        raise ValueError(f"{w}: missing parameter(s) {', '.join(missing)}")
    return pack_branch(ckind=C_PRINCIPAL, dkind=DIFF_ARD, rsc=True, values=values, xi=xi, where=w)


def pack_flow_dependent(params: dict) -> np.ndarray:
    """Packed (2, NPAR) parameter rows, shear branch first, from user parameters."""
    where = f"model {NAME!r}"
    if "material" in params:
        raise ValueError(f"{where}: a material preset is read by the caller, not here: pass "
                         "moldfiber.io.materials.orientation_sets(material) as the parameters")
    check_names(params, PARAMS, where)
    missing = [k for k in ("shear", "elongation") if k not in params]
    if missing:
        raise ValueError(f"{where}: missing {', '.join(missing)} parameters "
                         "(a material's: moldfiber.io.materials.orientation_sets)")
    xi = shape_factor(params, where)
    return np.stack([_branch_row("shear", params["shear"], xi, where),
                     _branch_row("elongation", params["elongation"], xi, where)])
