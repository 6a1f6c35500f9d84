"""Property test: the strip case with randomly drawn valid settings conserves mass, gives a finite
positive gate pressure and a realizable orientation tensor in every run.

The settings (flow rate, viscosity law and its constants, gap-wise layers, steps, growth, gap
thickness, orientation model of the registry and its parameters) are drawn by hypothesis with a
fixed derandomized search, on a coarse mesh (5 mm elements, 63 nodes): a few seconds a run.
``-m slow`` runs more examples.
"""

import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from moldfiber.physics.models import MODELS  # noqa: E402
from moldfiber.pipeline import hele_shaw as hs  # noqa: E402
from moldfiber.pipeline.case import run_case  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
STRIP_MESH = (ROOT / "meshes" / "strip.py").as_posix()

#: Typical parameters of the registry models (dimensionless; ARD b's of Phelps and Tucker's PP set).
TYPICAL = {"CI": 0.01, "kappa": 0.3, "omega": 0.7, "D1": 1.0, "D2": 0.8, "D3": 0.15, "b1": 1.924e-4,
           "CM": 0.6, "alpha": 0.6, "U0": 0.05}
MODEL_NAMES = ["flow_dependent", *sorted(MODELS)]


def _log_uniform(lo, hi):
    return st.floats(np.log10(lo), np.log10(hi)).map(lambda e: float(10.0 ** e))


VISCOSITY = st.one_of(
    st.builds(lambda mu: f'viscosity = {{ law = "newtonian", mu = {mu!r} }}', _log_uniform(10.0, 1e4)),
    st.builds(lambda m, n: f'viscosity = {{ law = "power_law", m = {m!r}, n = {n!r} }}',
              _log_uniform(1e2, 1e5), st.floats(0.2, 1.0)),
    st.builds(lambda T: f'preset = "pbt_gf30"\n[process]\nmelt_temperature = {T!r}', st.floats(500.0, 570.0)),
)

SETTINGS = st.fixed_dictionaries({
    "flow_rate": _log_uniform(1e-7, 1e-5),
    "material": VISCOSITY,
    "layers": st.integers(2, 6),
    "steps": st.integers(5, 20),
    "growth": st.floats(0.05, 1.0),
    "gap": st.floats(1e-3, 4e-3),
    "model": st.sampled_from(MODEL_NAMES),
    "closure": st.sampled_from(["ibof", "hybrid", "exact"]),
})


def _case_text(s):
    material = s["material"]
    process = f"flow_rate = {s['flow_rate']!r}\nswitchover = 1.0\n"
    if "[process]" in material:   # the preset's Cross-WLF law needs the melt temperature
        material, extra = material.split("\n[process]\n")
        process += extra + "\n"
    model = s["model"]
    if model == "flow_dependent":
        params = 'params = { material = "pbt_gf30" }'
    else:
        req = MODELS[model].required
        params = "params = { " + ", ".join(f"{k} = {TYPICAL[k]!r}" for k in req) + " }" if req else ""
    return (f'[mesh]\nfile = "{STRIP_MESH}"\nparams = {{ size = 5.0e-3 }}\n'
            f"[mesh.thickness]\ncavity = {s['gap']!r}\n"
            f"[material]\n{material}\n[process]\n{process}"
            f"[numerics]\nlayers = {s['layers']}\nsteps = {s['steps']}\ngrowth = {s['growth']!r}\n"
            "[output]\nframes = 0\norientation_frames = 0\n"
            f'[orientation]\nmodel = "{model}"\nclosure = "{s["closure"]}"\n{params}\n')


def _check_run(s):
    captured = []
    finish = hs._finish_orientation

    def spy(run, *args, **kw):
        captured.append(run.full_A())
        return finish(run, *args, **kw)

    with tempfile.TemporaryDirectory() as tmp, mock.patch.object(hs, "_finish_orientation", spy):
        path = Path(tmp) / "strip.toml"
        path.write_text(_case_text(s))
        summary = run_case(path, Path(tmp) / "out", progress=False)
    where = f"settings {s}"
    assert summary["max_mass_error"] < 1e-9, where
    p = np.asarray(summary["gate_pressure_Pa"], dtype=float)
    assert np.all(np.isfinite(p)) and summary["max_pressure_Pa"] > 0 and np.isfinite(summary["max_pressure_Pa"]), where
    assert not summary["short_shot"], where
    (A,) = captured
    assert np.all(np.isfinite(A)), where
    assert np.abs(A - np.swapaxes(A, -1, -2)).max() < 1e-12, where
    assert np.abs(np.trace(A, axis1=-2, axis2=-1) - 1.0).max() < 1e-8, where
    w = np.linalg.eigvalsh(A)
    assert w.min() >= -1e-6 and w.max() <= 1 + 1e-6, f"{where}: eigenvalues {w.min()} .. {w.max()}"


_COMMON = dict(deadline=None, derandomize=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@settings(max_examples=10, **_COMMON)
@given(SETTINGS)
def test_strip_with_random_valid_settings(s):
    _check_run(s)


@pytest.mark.slow
@settings(max_examples=60, **_COMMON)
@given(SETTINGS)
def test_strip_with_random_valid_settings_more_examples(s):
    _check_run(s)
