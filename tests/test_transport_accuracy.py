"""Accuracy of the orientation transport against independent references (DESIGN.md section 6).

* Center-gated disk, analytic Newtonian kinematics: ``disk_reference`` integrates
  ``dA/dr = f(A, L)/v_r`` along each layer with DOP853 at rtol 1e-11, an exact
  reference for the steady field behind the front (``run_disk_transport``).
* The same disk through the whole chain (``run_case`` on ``cases/disk.toml``):
  the filling solver's own velocities and gradients, compared with the same
  reference at every node's radius and the run's layer heights.
* Film-gated strip: in-plane uniform flow, each layer in simple shear
  ``L_13 = du/dz`` with ``u(z) = 3/2 U (1 - (z/b)^2)``; at ``x`` the layer has
  seen the strain ``gamma = 2 (z/b)(x/b)/(1 - (z/b)^2)``, and the reference is
  the pointwise integral of the model in simple shear up to that strain.

Errors are eigenvalue RMSDs (``eigenvalue_rmsd``). On one core (numba threads
pinned to 1) the default tests take about 45 s. Run ``python -m pytest tests/test_transport_accuracy.py -q -s``;
``-m slow`` adds refinement studies beyond the defaults (about 2 min).
"""

import dataclasses
from pathlib import Path

import meshio
import numpy as np
import pytest

from conftest import random_orientation
from moldfiber.pipeline.case import OrientationConfig, OutputConfig, load_case, run_case
from moldfiber.solvers.hele_shaw.gapwise import layer_positions
from moldfiber.solvers.ode import integrate_history
from moldfiber.physics.flowtype import manas_zloczower
from moldfiber.physics.kinetics import rate
from moldfiber.solvers.transport import OrientationTransport
from moldfiber.solvers.transport.disk import disk_reference, eigenvalue_rmsd, gap_layers, run_disk_transport
from moldfiber.io.materials import orientation_sets

ROOT = Path(__file__).resolve().parents[1]
PBT = orientation_sets("pbt_gf30")
#: components of A in the .vtu files, in the order ParaView reads a symmetric tensor
PARAVIEW_ORDER = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _order(e_coarse, e_fine):
    return float(np.log2(e_coarse / e_fine))


# ---------------------------------------------------------------------------------------------------
# a. center-gated disk, analytic kinematics


@pytest.fixture(scope="module")
def disk_rings():
    """run_disk_transport at 20, 40 and 80 rings (the default), everything else at its default."""
    return {n_r: run_disk_transport(n_r=n_r, params=PBT) for n_r in (20, 40, 80)}


def test_disk_default_resolution(disk_rings):
    """80 rings, 10 layers, implicit coupling, flow-dependent model + IBOF: RMSD below 0.01.

    Measured: 0.0046 over the probes r/b = 5, 10, 20, 30, 40 and all layers (0.7 s of transport).
    """
    res = disk_rings[80]
    per_probe = [eigenvalue_rmsd(res["A"][p], res["A_ref"][p]) for p in range(len(res["r_probe"]))]
    print(f"disk, 80 rings: RMSD {res['rmsd']:.4f} in {res['wall_time_s']:.2f} s; per probe "
          + ", ".join(f"r/b {r / 1e-3:.1f}: {e:.4f}" for r, e in zip(res["r_probe"], per_probe)))
    assert np.all(np.isfinite(res["A"]))
    assert res["rmsd"] < 0.01, res["rmsd"]


def test_disk_mesh_refinement(disk_rings):
    """The error falls at an observed order near 1 from 20 to 40 to 80 rings.

    Measured: RMSD 0.0231 / 0.0098 / 0.0046, observed orders 1.23 and 1.08 (solver tol 1e-4).
    Asserted: each refinement at least order 0.8.
    """
    e = {n: disk_rings[n]["rmsd"] for n in (20, 40, 80)}
    orders = [_order(e[20], e[40]), _order(e[40], e[80])]
    table = (f"RMSD 20 / 40 / 80 rings: {e[20]:.4f} / {e[40]:.4f} / {e[80]:.4f}; "
             f"observed order log2(e_coarse/e_fine): {orders[0]:.2f}, {orders[1]:.2f}")
    print("disk mesh refinement:", table)
    assert min(orders) > 0.8, table


def test_disk_time_step_refinement(disk_rings):
    """Halving the fill step (2 steps per ring) leaves the error where it is: the coupled
    backward-Euler system has no splitting error, its steady state is the discrete steady PDE.

    Measured at 80 rings: RMSD 0.0046 (1 step per ring) and 0.0047 (2). Asserted: within 10%.
    """
    e1 = disk_rings[80]["rmsd"]
    e2 = run_disk_transport(n_r=80, steps_per_ring=2, params=PBT)["rmsd"]
    print(f"disk time-step refinement, 80 rings: steps per ring 1: {e1:.4f}, 2: {e2:.4f}")
    assert abs(e2 - e1) < 0.1 * e1, (e1, e2)


def test_disk_split_coupling_is_worse(disk_rings):
    """Strang splitting (advection half steps around pointwise kinetics) carries an O(dt) error at
    steady state: at the same 40 rings it is several times worse than the coupled solve, and
    halving the step reduces it.

    Measured: split 0.045 (1 step per ring) and 0.029 (2) against 0.0099 coupled.
    Asserted: split > 2x coupled, and the split error falls by 20% when the step is halved.
    """
    e_imp = disk_rings[40]["rmsd"]
    e_split = {spr: run_disk_transport(n_r=40, coupling="split", steps_per_ring=spr, params=PBT)["rmsd"] for spr in (1, 2)}
    print(f"disk, 40 rings: coupled {e_imp:.4f}; split {e_split[1]:.4f} (1 step per ring), "
          f"{e_split[2]:.4f} (2 steps per ring)")
    assert e_split[1] > 2.0 * e_imp, (e_split, e_imp)
    assert e_split[2] < 0.8 * e_split[1], e_split


@pytest.mark.slow
def test_disk_refinement_beyond_the_default_at_tight_tolerance():
    """160 and 320 rings at solver tol 1e-6.

    Measured: RMSD 0.0048 (80, tol 1e-5) / 0.0028 (160) / 0.0025 (320): the error keeps falling but
    flattens (order 0.16 from 160 to 320). Asserted: 160 below 0.0035, 320 not above 160.
    """
    e = {n: run_disk_transport(n_r=n, tol=1e-6, params=PBT)["rmsd"] for n in (160, 320)}
    print(f"disk at tol 1e-6: 160 rings {e[160]:.4f}, 320 rings {e[320]:.4f}, order {_order(e[160], e[320]):.2f}")
    assert e[160] < 0.0035
    assert e[320] <= e[160]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known limitation: the Gauss-Seidel stopping error accumulates along "
                                        "the streamlines (at tol 1e-4: 0.0032 at 160 rings -> 0.0040 at 320)")
def test_disk_refinement_beyond_the_default_at_default_tolerance():
    """160 -> 320 rings at the default solver tolerance: the error should not grow."""
    e = {n: run_disk_transport(n_r=n, params=PBT)["rmsd"] for n in (160, 320)}
    print(f"disk at the default tol: 160 rings {e[160]:.4f}, 320 rings {e[320]:.4f}")
    assert e[320] <= e[160]


# ---------------------------------------------------------------------------------------------------
# b. the disk through the whole chain: run_case on cases/disk.toml


def _disk_case(size=None):
    case = load_case(ROOT / "cases" / "disk.toml")
    visc = case.material.viscosity or {}
    assert case.material.preset is None and visc.get("law") == "newtonian", \
        "cases/disk.toml is no longer Newtonian: the analytic reference needs a Newtonian viscosity"
    mesh = case.mesh if size is None else dataclasses.replace(case.mesh, params={**case.mesh.params, "size": size})
    return dataclasses.replace(case, mesh=mesh, orientation=OrientationConfig(model="flow_dependent", params=PBT),
                               output=OutputConfig(frames=0, orientation_frames=0))


def _read_final_A(path, n_layers):
    """Node coordinates (N, 2) m, layer heights (N, K) m and A (N, K, 3, 3) from orientation_final.vtu."""
    m = meshio.read(path)
    pts = m.points.reshape(-1, n_layers, 3)
    a6 = np.asarray(m.point_data["A"], dtype=float).reshape(-1, n_layers, 6)
    A = np.empty(a6.shape[:2] + (3, 3))
    for c, (i, j) in enumerate(PARAVIEW_ORDER):
        A[..., i, j] = A[..., j, i] = a6[..., c]
    return pts[:, 0, :2], pts[..., 2], A


def _chain_errors(size, tmp_path):
    """Run the disk case (mesh ``size`` m, None: the case's) and compare the final A with the reference.

    Returns eigenvalue RMSD, component RMSD in the global frame, per-band RMSDs, nodes, wall time.
    """
    case = _disk_case(size)
    K = case.numerics.layers
    b = 0.5 * case.mesh.thickness["cavity"]
    r0 = case.mesh.params["r0"]
    summary = run_case(case, tmp_path, progress=False)
    xy, z, A = _read_final_A(tmp_path / "orientation_final.vtu", K)
    zeta, _ = layer_positions(K)
    np.testing.assert_allclose(z / b, np.broadcast_to(zeta, z.shape), atol=1e-6)   # node*K + layer
    r = np.hypot(xy[:, 0], xy[:, 1])
    sel = (r >= 5 * b) & (r <= 40 * b)
    ru, inv = np.unique(r[sel], return_inverse=True)
    ref = np.empty((sel.sum(), K, 3, 3))          # polar frame (r, theta, z)
    done = {}
    for k, zk in enumerate(np.abs(zeta)):         # lower layers: the mirror image, same |z|
        key = round(float(zk), 12)
        if key not in done:
            done[key] = disk_reference(ru, zk * b, r0=r0, b=b, model="flow_dependent", **PBT)[inv]
        ref[:, k] = done[key]
    # the full tensor in the global frame: rotate by theta, mirror (A13, A23 -> -) below the midplane
    c, s = xy[sel, 0] / r[sel], xy[sel, 1] / r[sel]
    Qm = np.zeros((sel.sum(), 3, 3))
    Qm[:, 0, 0], Qm[:, 1, 0], Qm[:, 0, 1], Qm[:, 1, 1], Qm[:, 2, 2] = c, s, -s, c, 1.0
    ref_g = np.einsum("nij,nkjl,nml->nkim", Qm, ref, Qm)
    lower = zeta < -1e-12
    ref_g[:, lower, 0:2, 2] *= -1.0
    ref_g[:, lower, 2, 0:2] *= -1.0
    An, rs = A[sel], r[sel]
    bands = {f"{lo}-{hi}": eigenvalue_rmsd(An[(rs >= lo * b) & (rs <= hi * b)],
                                           ref[(rs >= lo * b) & (rs <= hi * b)])
             for lo, hi in ((5, 10), (10, 20), (20, 30), (30, 40))}
    return {"rmsd": eigenvalue_rmsd(An, ref), "component_rmsd": float(np.sqrt(np.mean((An - ref_g) ** 2))),
            "bands": bands, "nodes": int(sel.sum()), "n_nodes": summary["n_nodes"],
            "wall_s": summary["wall_time_s"], "tol": summary["orientation"]["tol"],
            "failed": summary["orientation"]["stats"].get("failed_solves", 0)}


def test_disk_case_through_the_whole_chain(tmp_path):
    """cases/disk.toml (Newtonian 500 Pa s, 1e-5 m^3/s, 1.5 mm mesh, 21 layers) with the flow-dependent
    model: the final A from orientation_final.vtu at every node with r/b in 5..40 against the exact
    disk reference. Asserted: eigenvalue RMSD within 0.02, and the full tensors in the global frame
    (which catches a wrong frame or a wrong mirror image) within 0.02 too.

    Measured: eigenvalue RMSD 0.0055 over 2830 nodes x 21 layers (0.0057 / 0.0056 / 0.0057 / 0.0053
    in the bands r/b 5-10 / 10-20 / 20-30 / 30-40), component RMSD 0.0034; run 14 s + reference 3 s.
    """
    res = _chain_errors(None, tmp_path)
    print(f"disk case, full chain ({res['n_nodes']} nodes, solver tol {res['tol']:g}, {res['wall_s']:.1f} s): "
          f"eigenvalue RMSD {res['rmsd']:.4f} over {res['nodes']} nodes, component RMSD "
          f"{res['component_rmsd']:.4f}; bands r/b " + ", ".join(f"{k}: {v:.4f}" for k, v in res["bands"].items()))
    assert res["failed"] == 0
    assert res["rmsd"] < 0.02, res
    assert res["component_rmsd"] < 0.02, res


@pytest.mark.slow
def test_disk_case_chain_mesh_refinement(tmp_path):
    """The chain on the disk case at mesh sizes 3, 1.5 (the case's) and 0.75 mm: the error falls.

    Measured: eigenvalue RMSD 0.0141 / 0.0055 / 0.0035 (observed orders 1.35, 0.66), component RMSD
    0.0085 / 0.0034 / 0.0021; 1243 / 4748 / 18507 nodes, runs of 5 / 15 / 56 s (about 90 s in all).
    """
    e = {}
    for size in (3e-3, 1.5e-3, 0.75e-3):
        res = _chain_errors(size, tmp_path / f"s{size:g}")
        e[size] = res["rmsd"]
        print(f"disk case chain, mesh {size * 1e3:g} mm ({res['n_nodes']} nodes, {res['wall_s']:.1f} s): "
              f"RMSD {res['rmsd']:.4f}, component RMSD {res['component_rmsd']:.4f}")
    orders = [_order(e[3e-3], e[1.5e-3]), _order(e[1.5e-3], e[0.75e-3])]
    print(f"observed orders {orders[0]:.2f}, {orders[1]:.2f}")
    assert e[0.75e-3] < e[1.5e-3] < e[3e-3], e


# ---------------------------------------------------------------------------------------------------
# c. film-gated strip: every layer in simple shear


def _strip_geometry():
    """Length, width, half gap (m) and mean velocity U (m/s) of cases/strip.toml."""
    case = load_case(ROOT / "cases" / "strip.toml")
    p = case.mesh.params
    b = 0.5 * case.mesh.thickness["cavity"]
    return p["L"], p["W"], b, case.process.flow_rate / (p["W"] * 2 * b)


def _strip_mesh(length, width, nx, ny):
    """Structured right triangles on [0, length] x [0, width]; points (N, 2) m, triangles, gate (x = 0)."""
    x, y = np.linspace(0.0, length, nx + 1), np.linspace(0.0, width, ny + 1)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    idx = np.arange(pts.shape[0]).reshape(nx + 1, ny + 1)
    a, bq, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return pts, np.concatenate([np.column_stack([a, bq, c]), np.column_stack([a, c, d])]), idx[0]


STRIP_STATIONS = (4.0, 10.0, 20.0, 40.0, 80.0)   # x/b, nodes of every grid below


def _strip_run(nx, *, ny=2, n_layers=10, model="flow_dependent", params=PBT, **settings):
    """Fill the strip (one column of nodes per step) with the analytic layer kinematics.

    Returns A (S, K, 3, 3) on the centre line at the stations nearest ``STRIP_STATIONS``, their x/b
    (S,), the layer heights z/b (K,) and the transport.
    """
    length, width, b, U = _strip_geometry()
    pts, tri, gate = _strip_mesh(length, width, nx, ny)
    zeta = gap_layers(n_layers)
    N = len(pts)
    u = np.zeros((N, n_layers, 2))
    u[..., 0] = 1.5 * U * (1.0 - zeta**2)
    L = np.zeros((N, n_layers, 3, 3))
    L[..., 0, 2] = -3.0 * U * zeta / b            # du/dz, negative above the midplane
    tr = OrientationTransport(pts, tri, n_layers, model=model, params=params, settings=settings)
    x = pts[:, 0]
    tr.filled |= x <= 1e-12
    times = np.linspace(0.0, length / U, nx + 1)
    for ta, tb in zip(times[:-1], times[1:]):
        tr.step(tb - ta, u, L, x <= U * tb * (1 + 1e-9), gate=gate, potential=-x)
    row = np.flatnonzero(np.isclose(pts[:, 1], width * (ny // 2) / ny))
    nodes = np.array([row[np.argmin(np.abs(x[row] - s * b))] for s in STRIP_STATIONS])
    return tr.A[nodes], x[nodes] / b, zeta, tr


def _shear_reference(x_over_b, zeta, model="flow_dependent", params=PBT):
    """A (S, K, 3, 3) after the strain gamma = 2 zeta (x/b) / (1 - zeta^2) of simple shear from I/3.

    Simple shear at G = 1 1/s (``L_13 = -1``: the sense of the layers above the midplane) up to
    t = gamma / G: the model is rate independent in simple shear (checked below).
    """
    gamma = 2.0 * zeta[None, :] * x_over_b[:, None] / (1.0 - zeta[None, :] ** 2)
    L = np.zeros((3, 3))
    L[0, 2] = -1.0
    order = np.argsort(gamma.ravel())
    out = integrate_history(np.eye(3) / 3.0, L, gamma.ravel()[order], model=model, rtol=1e-10, atol=1e-12,
                            **params)
    A = np.empty((gamma.size, 3, 3))
    A[order] = out
    return A.reshape(gamma.shape + (3, 3))


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_flow_dependent_model_is_rate_independent_in_simple_shear(rng, sense):
    """f(A, c L) = c f(A, L) for simple shear and c > 0 (Mz = 0.5 exactly: the shear branch alone),
    which lets one reference at G = 1 1/s stand for every layer's shear rate."""
    A = random_orientation(rng, 50, min_gap=1e-3)
    L = np.zeros((3, 3))
    L[0, 2] = sense
    assert manas_zloczower(L, clip=True) == 0.5
    f1 = rate(A, L, model="flow_dependent", **PBT)
    for c in (1e-3, 7.0, 5e4):
        fc = rate(A, c * L, model="flow_dependent", **PBT)
        np.testing.assert_allclose(fc, c * f1, rtol=1e-10, atol=1e-12 * c)


def test_strip_layers_follow_the_simple_shear_solution():
    """Every layer of the film-gated strip (cases/strip.toml: 100 x 10 x 2 mm, 1e-6 m^3/s) against the
    simple-shear solution at its accumulated strain, on the centre line at x/b = 4, 10, 20, 40, 80.

    Refinement study at solver tol 1e-6 (so that the discretisation error dominates):
    nx = 50 / 100 / 200 columns: eigenvalue RMSD 0.0070 / 0.0032 / 0.0018 (orders 1.1, 0.9); at
    nx = 100 (1 mm = b, the case's mesh size) per station 0.0066 / 0.0026 / 0.0014 / 0.0007 / 0.0002.
    The eigenvalues do not see the sense of the shear (the sign of A13), so the components are
    compared too: RMSD 0.0059 / 0.0028 / 0.0013.
    Tolerance: 0.005 at nx = 100 for both (1.5-2x the measured error, below the nx = 50 error),
    and the error must fall with every refinement.
    """
    e, e_comp, per_station = {}, {}, {}
    for nx in (50, 100, 200):
        A, xb, zeta, tr = _strip_run(nx, tol=1e-6)
        np.testing.assert_allclose(xb, STRIP_STATIONS)
        ref = _shear_reference(xb, zeta)
        e[nx] = eigenvalue_rmsd(A, ref)
        e_comp[nx] = float(np.sqrt(np.mean((A - ref) ** 2)))
        per_station[nx] = [eigenvalue_rmsd(A[s], ref[s]) for s in range(len(xb))]
        assert tr.stats.failed_solves == 0 and tr.stats.unconverged_steps == 0
    table = (f"eigenvalue RMSD nx 50 / 100 / 200: {e[50]:.4f} / {e[100]:.4f} / {e[200]:.4f}, orders "
             f"{_order(e[50], e[100]):.2f}, {_order(e[100], e[200]):.2f}; component RMSD "
             f"{e_comp[50]:.4f} / {e_comp[100]:.4f} / {e_comp[200]:.4f}; nx = 100 per station x/b "
             + ", ".join(f"{s:g}: {v:.4f}" for s, v in zip(STRIP_STATIONS, per_station[100])))
    print("strip:", table)
    assert e[100] < 0.005, table
    assert e_comp[100] < 0.005, table
    assert e[200] < e[100] < e[50], table
    assert e_comp[200] < e_comp[100] < e_comp[50], table


@pytest.mark.xfail(strict=True, reason="known limitation: the Gauss-Seidel stopping error accumulates along "
                                       "the streamlines, about tol per node, so far downstream the error grows "
                                       "under refinement (x/b = 80, default tol 1e-4: 0.0013 at nx 100, 0.0055 "
                                       "at nx 400; 0.0002 -> 0.0006 at tol 1e-5)")
def test_strip_error_falls_under_refinement_at_the_default_tolerance():
    """nx = 100 -> 400 at the default solver tolerance: the error at x/b = 80 should fall.

    Measured: 0.0013 (nx 100) -> 0.0055 (nx 400) at the default tol 1e-4 (0.0002 -> 0.0006 at tol 1e-5);
    at tol 1e-6: 0.0002 -> 0.00005.
    """
    e = {}
    for nx in (100, 400):
        A, xb, zeta, _ = _strip_run(nx)
        e[nx] = eigenvalue_rmsd(A[-1], _shear_reference(xb[-1:], zeta)[0])
    print(f"strip at the default tol, x/b = 80: nx 100 {e[100]:.4f}, nx 400 {e[400]:.4f}")
    assert e[400] < e[100]
