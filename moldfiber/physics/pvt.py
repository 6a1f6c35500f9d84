"""Pressure-volume-temperature behaviour of a melt: the two-domain modified Tait model.

``v(T, p) = v0(T) [1 - C ln(1 + p/B(T))] + vt(T, p)`` (m^3/kg), ``C = 0.0894``, with the transition
temperature ``Tt(p) = b5 + b6 p``: above it (melt) ``v0 = b1m + b2m (T - b5)``,
``B = b3m exp(-b4m (T - b5))``, ``vt = 0``; below it (solid) the ``s`` constants and
``vt = b7 exp(b8 (T - b5) - b9 p)``. Pure functions on arrays, SI units (K, Pa, m^3/kg).

References
----------
Tait, "Physics and Chemistry of the Voyage of H.M.S. Challenger", vol. 2, part 4 (1888);
Chang, Chen, Yang, Polym. Eng. Sci. 36 (1996) 1789, doi:10.1002/pen.10574 (the two-domain form);
Autodesk Moldflow Insight help, "2-domain modified Tait pvT model".
"""

from dataclasses import dataclass

import numpy as np

__all__ = ["Tait", "make_tait", "TAIT_C"]

TAIT_C = 0.0894
_KEYS = ("b5", "b6", "b1m", "b2m", "b3m", "b4m", "b1s", "b2s", "b3s", "b4s", "b7", "b8", "b9")


@dataclass(frozen=True, kw_only=True)
class Tait:
    """Two-domain Tait constants (SI units, see the module docstring)."""

    b5: float
    b6: float
    b1m: float
    b2m: float
    b3m: float
    b4m: float
    b1s: float
    b2s: float
    b3s: float
    b4s: float
    b7: float
    b8: float
    b9: float

    def _parts(self, T, p):
        T, p = np.broadcast_arrays(np.asarray(T, dtype=float), np.asarray(p, dtype=float))
        melt = T > self.b5 + self.b6 * p
        dT = T - self.b5
        v0 = np.where(melt, self.b1m + self.b2m * dT, self.b1s + self.b2s * dT)
        dv0 = np.where(melt, self.b2m, self.b2s)
        b4 = np.where(melt, self.b4m, self.b4s)
        B = np.where(melt, self.b3m, self.b3s) * np.exp(-b4 * dT)
        vt = np.where(melt, 0.0, self.b7 * np.exp(self.b8 * dT - self.b9 * p))
        return T, p, melt, v0, dv0, b4, B, vt

    def specific_volume(self, T, p):
        """``v(T, p)``, m^3/kg."""
        T, p, melt, v0, dv0, b4, B, vt = self._parts(T, p)
        return v0 * (1.0 - TAIT_C * np.log1p(p / B)) + vt

    def density(self, T, p):
        """``1 / v``, kg/m^3."""
        return 1.0 / self.specific_volume(T, p)

    def compressibility(self, T, p):
        """Isothermal compressibility ``-(1/v) dv/dp``, 1/Pa."""
        T, p, melt, v0, dv0, b4, B, vt = self._parts(T, p)
        v = v0 * (1.0 - TAIT_C * np.log1p(p / B)) + vt
        return (v0 * TAIT_C / (B + p) + np.where(melt, 0.0, self.b9 * vt)) / v

    def expansivity(self, T, p):
        """Volumetric thermal expansion ``(1/v) dv/dT``, 1/K."""
        T, p, melt, v0, dv0, b4, B, vt = self._parts(T, p)
        v = v0 * (1.0 - TAIT_C * np.log1p(p / B)) + vt
        # d/dT of ln(1 + p/B) = (p/B) b4 / (1 + p/B)
        dlog = (p / B) * b4 / (1.0 + p / B)
        dv = dv0 * (1.0 - TAIT_C * np.log1p(p / B)) - v0 * TAIT_C * dlog + np.where(melt, 0.0, self.b8 * vt)
        return dv / v


def make_tait(table, source="") -> Tait:
    """:class:`Tait` from a ``[pvt]`` table; a missing, unknown or non-finite constant is an error
    naming the source and the key."""
    where = f" in {source}" if source else ""
    table = {k: v for k, v in dict(table).items() if k != "source"}
    unknown = sorted(set(table) - set(_KEYS))
    missing = [k for k in _KEYS if k not in table]
    if unknown or missing:
        raise ValueError(f"[pvt]{where}: unknown constant(s) {unknown}, missing {missing}; expected {', '.join(_KEYS)}")
    vals = {k: float(table[k]) for k in _KEYS}
    bad = [k for k, v in vals.items() if not np.isfinite(v) or (k in ("b1m", "b1s", "b3m", "b3s", "b5") and v <= 0)]
    if bad:
        raise ValueError(f"[pvt]{where}: constant(s) {bad} must be finite (and b1m, b1s, b3m, b3s, b5 positive)")
    return Tait(**vals)
