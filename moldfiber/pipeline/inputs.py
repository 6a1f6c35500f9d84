"""What a case's tables resolve to before a solver runs: the viscosity law, the orientation model's
parameters and inlet, the preset tables of the material file."""

import numbers

from moldfiber.io.materials import load_material, with_orientation_sets
from moldfiber.physics.rheology import make_viscosity

__all__ = ["viscosity", "viscosity_spec", "check_melt_temperature", "orientation_params", "orientation_inlet", "preset_table",
           "MIN_MELT_K", "KELVIN"]

#: Lowest melt temperature (K) accepted with a polymer preset: no thermoplastic melt flows below it.
MIN_MELT_K = 373.15
#: 0 degC in K.
KELVIN = 273.15


def _preset_path(case):
    preset = case.material.preset
    return str((case.path.parent / preset).resolve()) if preset.endswith(".toml") else preset


def viscosity(case):
    """The viscosity law of the case: the inline ``[material] viscosity`` table, else the preset's."""
    spec, src = viscosity_spec(case)
    check_melt_temperature(case, spec, src)
    return make_viscosity(spec, temperature=case.process.melt_temperature, source=src)


def viscosity_spec(case):
    """(spec, source) of the case's viscosity law; its constants must be numbers."""
    mat = case.material
    spec, src = mat.viscosity, str(case.path)
    if mat.preset is not None:
        data = load_material(_preset_path(case))
        if spec is None:
            if "viscosity" not in data:
                raise ValueError(f"material {data['_file']} has no [viscosity] table")
            spec, src = data["viscosity"], data["_file"]
    if spec is None:
        raise ValueError(f"case file {case.path}: [material] needs a preset or a viscosity table")
    for k, v in spec.items():   # a string is never read as a number
        if k not in ("law", "source") and (isinstance(v, bool) or not isinstance(v, numbers.Real)):
            raise ValueError(f"viscosity law in {src}: {k} must be a number (SI units), got {v!r}")
    return spec, src


def _celsius_hint(T):
    return f"; if {T:g} is in Celsius, that is {T + KELVIN:g} K"


def check_melt_temperature(case, spec, src):
    """The melt temperature against the material's own limits: a polymer preset's melt above
    :data:`MIN_MELT_K`, a Cross-WLF melt above ``T* = D2`` (where its zero-shear viscosity diverges);
    an error names the values and the likely unit mistake (Celsius for Kelvin)."""
    T = case.process.melt_temperature
    if T is None:
        return
    where = f"case file {case.path}: [process] melt_temperature = {T:g} K"
    if case.material.preset is not None and T < MIN_MELT_K:
        raise ValueError(f"{where} is below {MIN_MELT_K:g} K, too cold for the polymer melt of preset "
                         f"{case.material.preset!r}: probably Celsius ({T:g} -> {T + KELVIN:g} K)")
    if spec.get("law") == "cross_wlf" and "D2" in spec and T <= float(spec["D2"]):
        raise ValueError(f"{where} is at or below the Cross-WLF T* = D2 = {float(spec['D2']):g} K of {src}, "
                         f"where the viscosity diverges" + _celsius_hint(T))


def orientation_params(case):
    """Model parameters of the case; ``flow_dependent`` takes the material preset's sets by default
    (a ``material`` key, given or defaulted, is replaced by that file's sets)."""
    o = case.orientation
    params = dict(o.params)
    for k, v in params.items():   # a string is never read as a number
        if k != "material" and not isinstance(v, (dict, list)) and (isinstance(v, bool)
                                                                    or not isinstance(v, numbers.Real)):
            raise ValueError(f"case file {case.path}: [orientation] params {k} must be a number (-), got {v!r}")
    if o.model == "flow_dependent" and not {"shear", "elongation", "material"} & params.keys():
        if case.material.preset is None:
            raise ValueError(f"case file {case.path}: [orientation] model flow_dependent needs params "
                             "(shear/elongation or material) or a [material] preset with orientation data")
        params["material"] = _preset_path(case)
    return with_orientation_sets(params)


def orientation_inlet(case):
    """The inlet tensor (3, 3) of ``[orientation] inlet``."""
    from moldfiber.solvers.transport.run import inlet_tensor

    return inlet_tensor(case.orientation.inlet, f"case file {case.path}: [orientation] inlet")


def preset_table(case, table, inline, what):
    """A table of the material preset (``[thermal]``, ``[pvt]``) unless given inline; (data, source)."""
    if inline is not None:
        return dict(inline), str(case.path)
    if case.material.preset is None:
        raise ValueError(f"case file {case.path}: {what} needs a [material] preset with a [{table}] table "
                         f"or an inline {table} table")
    data = load_material(_preset_path(case))
    if table not in data:
        raise ValueError(f"material {data['_file']} has no [{table}] table, needed by {what} of {case.path}")
    return dict(data[table]), data["_file"]
