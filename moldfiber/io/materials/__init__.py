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


def read_toml(path, kind):
    """Parse the TOML file ``path``; a syntax error is a ValueError naming ``kind`` and the file."""
    with Path(path).open("rb") as fh:
        try:
            return tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{kind} {path}: {exc}") from exc
