"""Material presets, stored as TOML data files beside this module.

Each file states its source. Sections: ``[orientation.shear]`` and
``[orientation.elongation]`` (flow-dependent model parameters), and
``[viscosity]`` (a viscosity law by name and its constants, SI units).
"""

import tomllib
from pathlib import Path

_HERE = Path(__file__).parent


def available() -> list[str]:
    """Names of the material presets shipped with moldfiber."""
    return sorted(p.stem for p in _HERE.glob("*.toml"))


def load_material(name_or_path) -> dict:
    """Load a material preset by name (``"pbt_gf30"``) or from a TOML file path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = _HERE / f"{name_or_path}.toml"
        if not path.exists():
            raise ValueError(
                f"unknown material preset {name_or_path!r}; valid presets: {', '.join(available())}"
            )
    if not path.exists():
        raise ValueError(f"material file {path} does not exist")
    data = read_toml(path, "material file")
    data.setdefault("name", path.stem)
    data["_file"] = str(path)
    return data


def orientation_sets(name_or_path) -> dict:
    """The flow-dependent model's ``shear`` and ``elongation`` sets (and ``xi``) of a material.

    Parameters
    ----------
    name_or_path : str or Path
        A preset name (``"pbt_gf30"``) or a material TOML file with the tables
        ``[orientation.shear]`` and ``[orientation.elongation]``.

    Returns
    -------
    dict
        ``shear`` and ``elongation`` parameter dicts, and ``xi`` when the file
        gives it: the parameters ``model="flow_dependent"`` takes.
    """
    data = load_material(name_or_path)
    where = f"material file {data['_file']}"
    ori = data.get("orientation")
    if not isinstance(ori, dict) or "shear" not in ori or "elongation" not in ori:
        raise ValueError(f"{where}: needs [orientation.shear] and [orientation.elongation] tables")
    out = {"shear": dict(ori["shear"]), "elongation": dict(ori["elongation"])}
    if "xi" in ori:
        out["xi"] = ori["xi"]
    return out


def with_orientation_sets(params: dict) -> dict:
    """Flow-dependent model parameters with a ``material`` key replaced by its sets.

    ``{"material": "pbt_gf30"}`` becomes the preset's ``shear``, ``elongation``
    and ``xi`` (``xi`` only when neither ``xi`` nor ``aspect_ratio`` is given);
    parameters without ``material`` are returned unchanged (as a copy).
    """
    params = dict(params)
    if "material" not in params:
        return params
    if "shear" in params or "elongation" in params:
        raise ValueError("model 'flow_dependent': give either material or shear/elongation parameters, not both")
    sets = orientation_sets(params.pop("material"))
    if "xi" not in params and "aspect_ratio" not in params and "xi" in sets:
        params["xi"] = sets["xi"]
    params["shear"], params["elongation"] = sets["shear"], sets["elongation"]
    return params


def read_toml(path, kind):
    """Parse the TOML file ``path``; a syntax error is a ValueError naming ``kind`` and the file."""
    with Path(path).open("rb") as fh:
        try:
            return tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{kind} {path}: {exc}") from exc
