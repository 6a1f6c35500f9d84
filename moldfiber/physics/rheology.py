"""Generalized-Newtonian viscosity laws of polymer melts, in a registry.

Every law is a pair of pure functions on arrays: the viscosity
``eta(gamma_dot)`` and its inverse in stress, the shear rate
``gamma_dot(tau)`` that solves ``tau = eta(gamma_dot) gamma_dot``. The
Hele-Shaw solver only needs the second one: through the gap the shear stress
is known, ``tau(z) = |z| |grad p|``.

The laws are isothermal at the melt temperature in this version: the
temperature enters Cross-WLF through its zero-shear viscosity only, and the
pressure dependence (``D3``) is evaluated at the reference pressure 0 Pa.

References
----------
Cross, "Rheology of non-Newtonian fluids", J. Colloid Sci. 20 (1965) 417,
doi:10.1016/0095-8522(65)90022-X.
Williams, Landel, Ferry, J. Am. Chem. Soc. 77 (1955) 3701, doi:10.1021/ja01619a008.
Autodesk Moldflow Insight help, "Cross-WLF viscosity model".
"""

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

__all__ = [
    "Viscosity",
    "VISCOSITY_LAWS",
    "make_viscosity",
    "newtonian_viscosity",
    "power_law_viscosity",
    "cross_wlf_viscosity",
    "cross_wlf_zero_shear",
]


def newtonian_viscosity(gamma_dot, *, mu):
    """Constant viscosity ``mu`` (Pa s), broadcast to the shape of ``gamma_dot`` (1/s)."""
    return np.full_like(np.asarray(gamma_dot, dtype=float), float(mu))


def newtonian_shear_rate(tau, *, mu):
    """Shear rate (1/s) at shear stress ``tau`` (Pa): ``tau / mu``."""
    return np.asarray(tau, dtype=float) / mu


def power_law_viscosity(gamma_dot, *, m, n):
    """Ostwald-de Waele viscosity ``m gamma_dot^(n-1)`` (Pa s).

    Parameters
    ----------
    gamma_dot : array_like
        Shear rate, 1/s (``> 0`` when ``n < 1``: the law has no zero-shear limit).
    m : float
        Consistency, Pa s^n.
    n : float
        Power-law index, dimensionless.
    """
    return m * np.asarray(gamma_dot, dtype=float) ** (n - 1.0)


def power_law_shear_rate(tau, *, m, n):
    """Shear rate (1/s) at shear stress ``tau`` (Pa): ``(tau/m)^(1/n)``."""
    return (np.asarray(tau, dtype=float) / m) ** (1.0 / n)


def cross_wlf_zero_shear(T, *, D1, D2, A1, A2, D3=0.0, pressure=0.0):
    """WLF zero-shear viscosity ``eta0(T, p)`` (Pa s).

    ``eta0 = D1 exp(-A1 (T - T*) / (A2 + D3 p + T - T*))`` with ``T* = D2 + D3 p``.
    T and D2 in K, D1 in Pa s, A1 dimensionless, A2 in K, D3 in K/Pa, p in Pa.
    """
    t_star = D2 + D3 * pressure
    dT = np.asarray(T, dtype=float) - t_star
    return D1 * np.exp(-A1 * dT / (A2 + D3 * pressure + dT))


def cross_wlf_viscosity(gamma_dot, *, n, tau_star, eta0):
    """Cross viscosity ``eta0 / (1 + (eta0 gamma_dot / tau_star)^(1-n))`` (Pa s).

    Parameters
    ----------
    gamma_dot : array_like
        Shear rate, 1/s.
    n : float
        High-shear power-law index, dimensionless, in (0, 1].
    tau_star : float
        Critical stress of the transition to shear thinning, Pa.
    eta0 : float
        Zero-shear viscosity, Pa s (:func:`cross_wlf_zero_shear`).
    """
    x = eta0 * np.asarray(gamma_dot, dtype=float) / tau_star
    return eta0 / (1.0 + x ** (1.0 - n))


def cross_wlf_shear_rate(tau, *, n, tau_star, eta0, tol=1e-13, max_iter=60):
    """Shear rate (1/s) of the Cross law at shear stress ``tau`` (Pa).

    With ``x = eta0 gamma_dot / tau_star`` and ``s = tau / tau_star`` the law is
    ``s = x / (1 + x^(1-n))``, monotone in ``x``; Newton on ``log x`` converges
    from ``x0 = s + s^(1/n)`` (exact in both limits).
    """
    s = np.asarray(tau, dtype=float) / tau_star
    out = np.zeros_like(s)
    pos = s > 0
    if not np.any(pos):
        return out
    sp = s[pos]
    a = 1.0 - n
    y = np.log(sp + sp ** (1.0 / n))
    log_s = np.log(sp)
    for _ in range(max_iter):
        xa = np.exp(a * y)
        g = y - np.log1p(xa) - log_s
        dg = 1.0 - a * xa / (1.0 + xa)
        step = g / dg
        y -= step
        if np.max(np.abs(step)) < tol:
            break
    out[pos] = np.exp(y) * tau_star / eta0
    return out


@dataclass(frozen=True, kw_only=True)
class _Law:
    name: str
    required: tuple
    optional: dict = field(default_factory=dict)
    positive: tuple = ()
    build: Callable = None  # (params, T) -> (viscosity(g), shear_rate(tau))
    doc: str = ""


def _build_newtonian(p, T):
    mu = p["mu"]
    return (lambda g: newtonian_viscosity(g, mu=mu), lambda t: newtonian_shear_rate(t, mu=mu))


def _build_power_law(p, T):
    m, n = p["m"], p["n"]
    return (lambda g: power_law_viscosity(g, m=m, n=n), lambda t: power_law_shear_rate(t, m=m, n=n))


def _build_cross_wlf(p, T):
    if T is None:
        raise ValueError("viscosity law 'cross_wlf' needs the melt temperature (K)")
    eta0 = float(cross_wlf_zero_shear(T, D1=p["D1"], D2=p["D2"], A1=p["A1"], A2=p["A2"], D3=p["D3"]))
    if not np.isfinite(eta0) or eta0 <= 0:
        raise ValueError(f"cross_wlf: zero-shear viscosity at T = {T} K is {eta0} Pa s; check D1, D2, A1, A2")
    n, ts = p["n"], p["tau_star"]
    return (
        lambda g: cross_wlf_viscosity(g, n=n, tau_star=ts, eta0=eta0),
        lambda t: cross_wlf_shear_rate(t, n=n, tau_star=ts, eta0=eta0),
    )


VISCOSITY_LAWS = {
    "newtonian": _Law(name="newtonian", required=("mu",), positive=("mu",), build=_build_newtonian,
                      doc="mu: viscosity, Pa s"),
    "power_law": _Law(name="power_law", required=("m", "n"), positive=("m", "n"), build=_build_power_law,
                      doc="m: consistency, Pa s^n; n: index"),
    "cross_wlf": _Law(name="cross_wlf", required=("n", "tau_star", "D1", "D2", "A1", "A2"),
                      optional={"D3": 0.0}, positive=("n", "tau_star", "D1", "A2"), build=_build_cross_wlf,
                      doc="n; tau_star, Pa; D1, Pa s; D2, K; A1; A2, K; D3, K/Pa"),
}


@dataclass(frozen=True, kw_only=True)
class Viscosity:
    """A viscosity law with its constants, at a fixed melt temperature.

    Attributes
    ----------
    law : str
        Registry name (``VISCOSITY_LAWS``).
    params : Mapping
        The law's constants, SI units.
    temperature : float or None
        Melt temperature, K (used by temperature-dependent laws).
    """

    law: str
    params: Mapping
    temperature: float | None = None
    _fns: tuple = field(default=None, repr=False, compare=False)

    def viscosity(self, gamma_dot):
        """Viscosity (Pa s) at shear rate ``gamma_dot`` (1/s)."""
        return self._fns[0](gamma_dot)

    def shear_rate(self, tau):
        """Shear rate (1/s) at shear stress ``tau`` (Pa), the inverse of ``tau = eta gamma_dot``."""
        return self._fns[1](np.abs(np.asarray(tau, dtype=float)))


def make_viscosity(spec: Mapping, *, temperature: float | None = None, source: str = "") -> Viscosity:
    """Build a :class:`Viscosity` from ``{"law": name, **constants}``.

    Parameters
    ----------
    spec : Mapping
        ``law`` (a name in ``VISCOSITY_LAWS``) and the law's constants in SI units.
    temperature : float, optional
        Melt temperature, K.
    source : str
        Where the spec came from (a file name), quoted in error messages.

    Raises
    ------
    ValueError
        Unknown law (the message lists the valid ones), a missing or unknown
        constant, a constant that must be positive and is not, an index n
        outside (0, 1] for shear-thinning laws.
    """
    where = f" in {source}" if source else ""
    spec = dict(spec)
    name = spec.pop("law", None)
    if name not in VISCOSITY_LAWS:
        raise ValueError(f"unknown viscosity law {name!r}{where}; valid laws: {', '.join(sorted(VISCOSITY_LAWS))}")
    law = VISCOSITY_LAWS[name]
    spec.pop("source", None)  # free text documenting the data
    unknown = sorted(set(spec) - set(law.required) - set(law.optional))
    if unknown:
        raise ValueError(f"viscosity law {name!r}{where}: unknown constant(s) {unknown}; expected {law.doc}")
    missing = [k for k in law.required if k not in spec]
    if missing:
        raise ValueError(f"viscosity law {name!r}{where}: missing constant(s) {missing}; expected {law.doc}")
    params = {**law.optional, **{k: float(v) for k, v in spec.items()}}
    for k in law.positive:
        if not (np.isfinite(params[k]) and params[k] > 0):
            raise ValueError(f"viscosity law {name!r}{where}: {k} must be positive, got {params[k]}")
    if "n" in params and name != "newtonian" and not params["n"] <= 1.0:
        raise ValueError(f"viscosity law {name!r}{where}: n must be in (0, 1], got {params['n']}")
    if temperature is not None and not temperature > 0:
        raise ValueError(f"melt temperature must be positive (K), got {temperature}")
    fns = law.build(params, temperature)
    return Viscosity(law=name, params=params, temperature=temperature, _fns=fns)
