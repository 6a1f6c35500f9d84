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
    with path.open("rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"material file {path}: {exc}") from exc
    data.setdefault("name", path.stem)
    data["_file"] = str(path)
    return data
