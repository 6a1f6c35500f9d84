"""Shared fixtures and random-input helpers for the test suite.

All random data come from the seeded ``rng`` fixture (STYLE.md point 9), so
every failure reproduces; a test that draws from numpy's global (unseeded)
generator fails (the ``pytest_runtest_*`` wrappers below). The helpers draw physically meaningful inputs:
realizable orientation tensors as weighted sums of dyads ``p p`` over random
unit vectors, and traceless (incompressible) velocity gradients of a chosen
Frobenius norm.
"""

import os
from pathlib import Path

import numpy as np
import pytest

SEED = 20261214

#: Typical values of every model parameter name of the registry, used to build
#: parameter sets generically from ``ModelSpec.required`` / ``optional``.
#: ARD b's: Phelps & Tucker (2009) glass-fiber PP set.
TYPICAL = {
    "CI": 0.01, "kappa": 0.3, "omega": 0.7,
    "D1": 1.0, "D2": 0.8, "D3": 0.15,
    "b1": 1.924e-4, "b2": 5.839e-3, "b3": 4.0e-2, "b4": 1.168e-5, "b5": 0.0,
    "CM": 0.6, "alpha": 0.6, "beta": 0.3, "U0": 0.05,
}


#: The public DFS shear data (Meyer et al. 2020): ``$MOLDFIBER_DFS_DATA`` or the
#: ``shared/reference`` folder beside the repository.
DFS_DATA = Path(os.environ.get("MOLDFIBER_DFS_DATA")
                or Path(__file__).resolve().parents[2] / "shared" / "reference" / "dfs_shear_meyer2020")


@pytest.fixture
def dfs_data():
    """The DFS shear data folder; the test is skipped when it is absent."""
    if not (DFS_DATA / "volfrac10").is_dir():
        pytest.skip(f"DFS data not found at {DFS_DATA} (set $MOLDFIBER_DFS_DATA)")
    return DFS_DATA


@pytest.fixture
def rng():
    """The one seeded random generator of the suite."""
    return np.random.default_rng(SEED)


def random_unit_vectors(rng, n):
    """(n, 3) unit vectors, uniform on the sphere."""
    p = rng.normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


def random_orientation(rng, n, *, n_fibers=4, min_gap=0.0):
    """(n, 3, 3) realizable orientation tensors ``sum_k w_k p_k p_k``.

    Weights are Dirichlet-distributed, so the tensors range from nearly
    aligned to nearly isotropic. With ``min_gap`` > 0, samples whose sorted
    eigenvalues are closer than ``min_gap`` are redrawn (models that use the
    eigenvectors of A are only well defined, and only comparable between two
    codes, at distinct eigenvalues).
    """
    out = []
    while len(out) < n:
        p = random_unit_vectors(rng, n_fibers)
        w = rng.dirichlet(np.full(n_fibers, 0.7))
        A = np.einsum("k,ki,kj->ij", w, p, p)
        A = 0.5 * (A + A.T)
        A += (1.0 - np.trace(A)) / 3.0 * np.eye(3)
        if min_gap > 0.0 and np.min(np.diff(np.linalg.eigvalsh(A))) < min_gap:
            continue
        out.append(A)
    return np.array(out)


def random_velocity_gradient(rng, n, *, scale=1.0, traceless=True):
    """(n, 3, 3) random velocity gradients (1/s) of Frobenius norm ``scale``."""
    L = rng.normal(size=(n, 3, 3))
    if traceless:
        L -= np.trace(L, axis1=-2, axis2=-1)[:, None, None] * np.eye(3) / 3.0
    return scale * L / np.linalg.norm(L, axis=(-2, -1), keepdims=True)


def random_rotation(rng, n):
    """(n, 3, 3) random proper rotation matrices (QR of Gaussian matrices)."""
    Q, R = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    Q = Q * np.sign(np.diagonal(R, axis1=-2, axis2=-1))[:, None, :]
    det = np.linalg.det(Q)
    Q[det < 0, :, 0] *= -1.0
    return Q


def typical_params(spec, **override):
    """A complete parameter dict for a registry model (``MODELS[name]``)."""
    names = [*spec.required, *spec.optional]
    if "omega" in names and "D1" in names:  # never both: omega is a shorthand for D
        names.remove("omega")
    params = {k: TYPICAL[k] for k in names}
    params.update(override)
    return params


def simple_shear(G=1.0):
    """Velocity gradient of simple shear u = (G y, 0, 0), 1/s."""
    L = np.zeros((3, 3))
    L[0, 1] = G
    return L


def planar_elongation(e=1.0):
    """Velocity gradient of planar elongation u = (e x, -e y, 0), 1/s."""
    return np.diag([e, -e, 0.0])


def uniaxial_elongation(e=1.0):
    """Velocity gradient of uniaxial elongation along x, 1/s."""
    return np.diag([e, -0.5 * e, -0.5 * e])


def rigid_rotation(w=1.0):
    """Velocity gradient of a rigid rotation about z, 1/s."""
    L = np.zeros((3, 3))
    L[0, 1] = w
    L[1, 0] = -w
    return L


def _global_random_state():
    state = np.random.get_state()
    return state[1].copy(), state[2:]


def _check_global_random_state(before, item, phase):
    key, rest = before
    state = np.random.get_state()
    if not (np.array_equal(key, state[1]) and rest == state[2:]):
        raise AssertionError(
            f"{item.nodeid} drew from numpy's global random generator during {phase}: nothing seeds it, "
            "so the draw does not reproduce; draw from the rng fixture or a generator of a stated seed")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    """Every test phase (setup with its fixtures, call, teardown) leaves numpy's global generator as it
    found it: an unseeded ``np.random.*`` draw, or a library's ``random_state=None``, fails the test."""
    before = _global_random_state()
    result = yield
    _check_global_random_state(before, item, "setup")
    return result


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    before = _global_random_state()
    result = yield
    _check_global_random_state(before, item, "the test")
    return result


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item, nextitem):
    before = _global_random_state()
    result = yield
    _check_global_random_state(before, item, "teardown")
    return result


@pytest.fixture(scope="module")
def one_numba_thread():
    """Pin numba to one thread for a module: parallel kernels launched on tiny inputs slow down
    many-fold when the cores are busy."""
    from moldfiber.jit import set_threads

    old = set_threads(1)
    yield
    set_threads(old)


def newtonian_case_text(mesh, *, layers=4, steps=10, frames=3, output="", extra=""):
    """The text of a coarse Newtonian case (500 Pa s, 1e-6 m^3/s, filled at the set rate to the end):
    ``mesh`` is the body of its ``[mesh]`` table; ``output`` adds lines to ``[output]``, ``extra`` whole
    tables."""
    return f"""
[mesh]
{mesh.strip()}
[material]
viscosity = {{ law = "newtonian", mu = 500.0 }}
[process]
flow_rate = 1.0e-6
switchover = 1.0
[numerics]
layers = {layers}
steps = {steps}
[output]
frames = {frames}
{output}{extra}"""


def strip_case_text(*, size=4.0e-3, layers=4, steps=10, output="", extra=""):
    """The text of a coarse Newtonian strip case (meshes/strip.py, 100 x 10 x 2 mm, 500 Pa s, 1e-6 m^3/s):
    the one case file of the pipeline tests; ``output`` adds lines to ``[output]``, ``extra`` whole tables."""
    mesh = (Path(__file__).resolve().parents[1] / "meshes" / "strip.py").as_posix()
    return newtonian_case_text(f"""
file = "{mesh}"
params = {{ size = {size:.1e} }}
[mesh.thickness]
cavity = 2.0e-3""", layers=layers, steps=steps, output=output, extra=extra)


def section_case_text(*, size, length, steps, extra=""):
    """The text of a Newtonian x-z section case for ``stokes_2d`` (meshes/section.py, 500 Pa s,
    1e-6 m^3/s over a 10 mm width); ``extra`` adds whole tables."""
    mesh = (Path(__file__).resolve().parents[1] / "meshes" / "section.py").as_posix()
    return f"""
[mesh]
file = "{mesh}"
params = {{ size = {size:.1e}, length = {length} }}
[material]
viscosity = {{ law = "newtonian", mu = 500.0 }}
[process]
flow_rate = 1.0e-6
[numerics]
solver = "stokes_2d"
steps = {steps}
[stokes]
width = 0.01
[output]
frames = 2
{extra}"""
