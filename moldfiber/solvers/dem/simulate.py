"""Time loop of the inertia-free DEM: neighbour list, contacts, PCG solve, exact background update.

Per step: (1) candidate pairs from the Verlet list (rebuilt when a bound on
the relative motion exceeds the skin), (2) contact coefficients of the regime
law, (3) PCG for the disturbance velocities, solved a few times per step: each
re-solve adds the contacts that exceed the Coulomb limit to the slipping ones and
re-linearises the lubrication films at the end-of-step gap (Newton; see
:func:`~moldfiber.solvers.dem.contacts.film_linearization`), (4) the step size: at most
``max_strain`` of imposed strain, no approaching gap may close by more than
``gap_fraction`` of ``max(h, delta_sur)``: contacts, films, listed pairs beyond
the lubrication cut-off and fiber ends near walls (so nothing closes through the
cut-off unseen), no fiber end moves more than ``max_move`` diameters relative to
the flow, (5) the update: the background
motion exactly (``x <- expm(L dt) x``, ``p <- expm((W + xi D) dt) p``), the
disturbance by an explicit Euler step, then ``p`` renormalised.
"""

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from moldfiber.solvers.dem.chains import ChainModel, chain_segments
from moldfiber.solvers.dem.contacts import film_linearization, pair_contacts, wall_contacts
from moldfiber.solvers.dem.hydro import drag_coefficients, jeffery_omega, propagator
from moldfiber.solvers.dem.neighbours import find_pairs
from moldfiber.solvers.dem.params import FiberSpec, InteractionParams
from moldfiber.solvers.dem.solver import apply_operator, contact_rhs, pcg

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class StepControl:
    """Step-size control and solver tolerances.

    Attributes
    ----------
    max_strain : imposed strain per step (rate x dt), - (0.01).
    gap_fraction : an approaching gap h closes by at most this fraction of max(h, delta_sur) per
        step, - (0.8: with explicit films, on the 3337-fiber random RVE below, to strain 0.5, 118
        steps and 18706 PCG iterations, smallest gap 0.0003 d; 0.5: 164 steps, 23725 iterations;
        1.0: 90 steps, a contact at -0.0027 d; A11 the same to 1e-4. With implicit films the
        closure is that of the end-of-step resistance and the same limit rarely binds).
    implicit_films : the lubrication resistance of an approaching film at its end-of-step gap
        (backward Euler in h, Newton in the re-solves) instead of at its start gap (True). An
        explicit film under a load F must not close by more than a fraction of itself per step,
        i.e. dt < tau = K / F, and in a random packing some film always sets that limit (1159
        steps for the seed Table 6 run, 580 per unit strain). Implicit: a loaded film closes to
        about h / (1 + dt / tau) and the imposed strain sets the step; on the RVE below to
        strain 0.5 (k_n 4000 (l/d) mu l rate), 50 steps and 9167 PCG iterations against 121 and
        18813, smallest gap +0.0006 d against +0.0001 d. Validated against the analytic two-fiber approach: first order in dt
        (tests/test_micro_contacts.py).
        Run time against error (``python benchmarks/dem_tolerance.py``, the RVE below to strain
        0.5, |A - A_ref| against a run at a quarter of the strain per step, cg_tol 1e-7 and
        gap_fraction 0.2; k_n 8000 (l/d) mu l rate): implicit 50 / 100 steps at max_strain 0.01 /
        0.005 give 8.9e-5 / 4.2e-5, explicit (max_move 0.2) 109 steps 2.9e-5; the error is the
        step's, about first order, and the scheme lets the step follow the imposed strain.
    film_tol : a re-solve is needed while a film's end gap moved by more than this fraction of
        itself since its linearisation, -.
    max_move : largest end displacement relative to the flow per step, in fiber diameters, -; None:
        1.0 for rigid fibers, an accuracy cap on the explicit disturbance update, and 0.2 for
        chains (their joints and bending follow the disturbance motion; at 1.0 a stiff chain's
        period in shear is off Jeffery's by 2.1 %). It was 0.2 for all, the guard against a pair
        beyond the lubrication cut-off (0.5 d) closing through it unseen; that guard is now the
        gap rule on those pairs and on fiber ends near walls. A cluster held together by its
        contacts moves against the elongation at about rate x its size, so at 0.2 d the motion
        set 129 of the first 168 steps of the seed Table 6 run to strain 0.75; without the cap,
        92 steps, A the same to 1e-4.
    min_dt_fraction : the smallest step as a fraction of the strain-limited one, -.
    max_dt : None or the longest step, s (None: ``max_strain / rate``, or ``t_end / 100`` without
        a flow; force-driven tests set it).
    cg_tol, cg_maxiter : PCG relative residual and iteration cap. 1e-4: on a random 18.2 % RVE
        (3337 fibers, ``generate_rve(method="grow")``) to Hencky strain 0.5 (gap_fraction 0.5),
        23725 PCG iterations against 50334 at 1e-6 and 63143 at 1e-7, with A and the five layers' A within
        7e-6 of the 1e-7 run (``python benchmarks/dem_tolerance.py``); 1e-6 was
        2.8 times faster than 1e-9 on a 15 % RVE.
    friction_sweeps : re-solves per step (stick/slip decision and film Newton updates); 2: on the
        RVE below to strain 0.5, 150 solves and 11157 PCG iterations against 194 and 12279 at 3, A
        within 8.9e-5 of the reference run against 8.3e-5 (k_n 4000: 9656 against 10703, 6.9e-5
        against 7.0e-5).
    dt_growth : a step is at most this factor longer than the last one, - (1.1: where the gap
        closure limits nearly every step, as in random RVEs, a step that asks for more than the
        limit is solved again; on the 3337-fiber RVE above, at cg_tol 1e-6 and gap_fraction 0.5,
        1.1 needs 32 repeated steps and 49824 PCG iterations to strain 0.5, 1.25 61 and 56935).
    """

    max_strain: float = 0.01
    gap_fraction: float = 0.8
    max_move: float | None = None
    min_dt_fraction: float = 1e-3
    max_dt: float | None = None
    cg_tol: float = 1e-4
    cg_maxiter: int = 2000
    friction_sweeps: int = 2
    dt_growth: float = 1.1
    implicit_films: bool = True
    film_tol: float = 0.1

    def __post_init__(self):
        if self.max_move is not None and not self.max_move > 0:
            raise ValueError(f"StepControl.max_move must be None or > 0 (diameters), got {self.max_move!r}")
        for k in ("max_strain", "gap_fraction", "min_dt_fraction", "cg_tol"):
            if not getattr(self, k) > 0:
                raise ValueError(f"StepControl.{k} must be > 0, got {getattr(self, k)!r}")
        if self.max_dt is not None and not self.max_dt > 0:
            raise ValueError(f"StepControl.max_dt must be None or > 0 (s), got {self.max_dt!r}")
        if not self.film_tol > 0:
            raise ValueError(f"StepControl.film_tol must be > 0, got {self.film_tol!r}")
        if not self.dt_growth >= 1.0:
            raise ValueError(f"StepControl.dt_growth must be >= 1, got {self.dt_growth!r}")


@dataclass
class Result:
    """Output of :func:`simulate`: times (s), imposed strain (-), A (nt, 3, 3), A by
    layers in y (nt, n_layers, 3, 3), final x, p, the smallest gap per output interval (m:
    over the closest points of every pair in the Verlet list and the wall contacts, at
    the start of each step; before, only the contact points were seen, which missed the
    middle of nearly parallel pairs) and a stats dict (steps, pair rebuilds, PCG iterations,
    seconds per phase). For chains x and p are the fibers' centroids and end-to-end
    directions, ``segments`` holds the segments' (x, p) and the snapshots hold segments."""

    t: np.ndarray
    strain: np.ndarray
    A: np.ndarray
    A_layers: np.ndarray
    x: np.ndarray
    p: np.ndarray
    min_gap: np.ndarray
    stats: dict = field(default_factory=dict)
    snapshots: list = field(default_factory=list)
    segments: tuple | None = None


def orientation_tensor(p):
    """A = mean(p p) (seed eq. 37) of (N, 3) directions."""
    return np.einsum("ni,nj->ij", p, p) / max(len(p), 1)


def layer_tensors(x, p, ylo, yhi, n_layers):
    """A of each of ``n_layers`` equal layers in y between ylo and yhi (nan if empty)."""
    k = np.clip(((x[:, 1] - ylo) / (yhi - ylo) * n_layers).astype(int), 0, n_layers - 1)
    out = np.full((n_layers, 3, 3), np.nan)
    for m in range(n_layers):
        sel = k == m
        if sel.any():
            out[m] = orientation_tensor(p[sel])
    return out


def _check_state(x, p):
    x = np.array(x, dtype=float)
    p = np.array(p, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or p.shape != x.shape:
        raise ValueError(f"x and p must both have shape (N, 3); got {x.shape} and {p.shape}")
    norm = np.linalg.norm(p, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-6):
        raise ValueError("p must hold unit vectors (|p| = 1 within 1e-6)")
    return x, p / norm[:, None]


def simulate(x, p, *, fiber: FiberSpec, flow, viscosity: float, t_end: float,
             interactions: InteractionParams = InteractionParams(), control: StepControl = StepControl(),
             n_out: int = 101, n_layers: int = 5, external_force=None, snapshot_every: int = 0,
             initial_segments=None, on_step=None, clock=time.perf_counter):
    """Run the DEM from state (x, p) to ``t_end``.

    Parameters
    ----------
    x, p : (N, 3) fiber centres (m) and unit directions.
    fiber : geometry; flow : :class:`~moldfiber.solvers.dem.flows.Unbounded`, ``SimpleShear``
        or ``PlanarElongation``; viscosity : Pa s; t_end : s.
    interactions : the regime law (``enabled=False``: isolated fibers).
    external_force : None, (N, 3) array or ``f(t, x, p) -> (N, 3)`` of forces on the
        fiber centres, N (used by the two-fiber tests).
    n_out : number of output times (uniform in t, including 0 and t_end).
    snapshot_every : keep (t, x, p) at every k-th output (0: none).
    initial_segments : chains only: (xs, ps) of shape (N n_s, 3) to start from bent chains
        (segment k of fiber f in row ``f n_s + k``); default straight chains along p.
    on_step : None or ``f(t, x, p, stats)`` called after every step with the new state
        (diagnostics, e.g. ``benchmarks/dem_overlaps.py``); for chains x, p are segments.

    Returns
    -------
    Result
    """
    if not t_end > 0:
        raise ValueError(f"t_end must be > 0 (s), got {t_end!r}")
    if n_out < 2:
        raise ValueError(f"n_out must be >= 2, got {n_out}")
    x, p = _check_state(x, p)
    L = flow.L
    rate = flow.rate
    xi = fiber.xi
    zeta = np.array(drag_coefficients(fiber, viscosity))
    ip = interactions.resolved(fiber, viscosity, rate)
    hl, a, d = 0.5 * fiber.length, 0.5 * fiber.diameter, fiber.diameter
    K = 6.0 * np.pi * viscosity * a * a
    dt_nom = control.max_strain / rate if rate > 0 else t_end / 100.0
    if control.max_dt is not None:
        dt_nom = min(dt_nom, control.max_dt) if rate > 0 else control.max_dt
    chain = None
    if fiber.n_segments > 1:
        # the bodies of the balance are the segments; A and the layers use the fibers
        chain = ChainModel(fiber, viscosity, len(x))
        if initial_segments is None:
            x, p = chain_segments(x, p, fiber)
        else:
            x, p = _check_state(*initial_segments)
            if len(x) != chain.n_fibers * chain.ns:
                raise ValueError(f"initial_segments must hold N n_segments = {chain.n_fibers * chain.ns} rows, "
                                 f"got {len(x)}")
        hl, zeta = chain.hl, chain.zeta
        dt_nom = min(dt_nom, chain.dt_limit())
    N = len(x)
    dt_min = control.min_dt_fraction * dt_nom
    max_move = control.max_move if control.max_move is not None else (0.2 if chain is not None else 1.0)
    cut = d + ip.delta_lub + ip.skin
    # Verlet list: the axis distance of two segments changes through the background motion
    # at most at |L| D + 2 hl |D|_2 for a distance D (every point of a rigid Jeffery segment
    # moves at L X + s (pdot_J - L p), and |pdot_J - L p| <= |D|_2 for xi <= 1), i.e. at most
    # |L| cut + 2 hl |D|_2 while D <= cut; the disturbance motion adds the ends' displacements.
    # Chains (segments move with their fiber's rotation plus a stretch) keep the coarser
    # bound |L| (2 l + cut).
    Lnorm = np.linalg.norm(L)
    Dnorm = np.abs(np.linalg.eigvalsh(0.5 * (L + L.T))).max()
    skin_rate = Lnorm * cut + 2.0 * hl * Dnorm if fiber.n_segments == 1 else Lnorm * (2 * fiber.length + cut)

    t_out = np.linspace(0.0, t_end, n_out)
    A = np.empty((n_out, 3, 3))
    A_layers = np.empty((n_out, n_layers, 3, 3))
    min_gap = np.full(n_out, np.inf)
    snaps = []
    stats = dict(steps=0, rebuilds=0, cg_iterations=0, solves=0, slips=0, film_updates=0, dt_limited=0,
                 limit_film=0, limit_contact=0, limit_far=0, limit_move=0,
                 t_neighbours=0.0, t_contacts=0.0, t_solve=0.0, t_update=0.0, n_fibers=N)

    def fibers(t):
        if chain is None:
            return x, p
        _, xc, pc = chain.frame(x, p, flow.box(t))
        return xc, pc

    def record(k, t):
        xf, pf = fibers(t)
        A[k] = orientation_tensor(pf)
        lo, size, _, _ = flow.box(t)
        if size[1] > 1e29:
            ylo = xf[:, 1].min()
            yhi = ylo + max(xf[:, 1].max() - ylo, 1e-9 * fiber.length)
        else:
            ylo, yhi = lo[1], lo[1] + size[1]
        A_layers[k] = layer_tensors(xf, pf, ylo, yhi, n_layers)
        if snapshot_every and k % snapshot_every == 0:
            snaps.append((t, x.copy(), p.copy()))

    record(0, 0.0)
    t, k_out = 0.0, 1
    pairs = None
    t_build, disp = 0.0, np.zeros(N)
    y = np.zeros((N, 6))
    dt = dt_want = dt_nom
    prop_cache = {}
    empty_i = np.empty(0, np.int64)
    while k_out < n_out:
        # the controller's step grows from the last step it chose, not from a step cut short to hit
        # an output time (a sliver of 1e-15 s would otherwise take hundreds of steps to grow back);
        # a remainder below two steps is split evenly
        dt_want = min(dt_nom, control.dt_growth * dt_want)
        left = t_out[k_out] - t
        dt = left if left <= dt_want * (1.0 + 1e-9) else (0.5 * left if left < 2.0 * dt_want else dt_want)
        lo, size, per, off = flow.box(t)
        t0 = clock()
        if ip.enabled and (pairs is None or skin_rate * (t - t_build) + 2.0 * disp.max(initial=0.0) > ip.skin):
            pairs = find_pairs(x, p, hl, cut, lo, size, per, off)
            if chain is not None:
                pairs = chain.filter_pairs(pairs)
            t_build, disp = t, np.zeros(N)
            stats["rebuilds"] += 1
        t1 = clock()
        stats["t_neighbours"] += t1 - t0
        U0 = x @ L.T
        if chain is not None:
            xu, xc, pc = chain.frame(x, p, (lo, size, per, off))
            corr = chain.correction(xu, xc, pc, L)
            U0 += corr
        Om0 = jeffery_omega(p, L, xi)
        fext = np.zeros((N, 6))
        if external_force is not None:
            fext[:, :3] = external_force(t, x, p) if callable(external_force) else external_force
        if chain is not None:
            fext[:, 3:] += chain.torques(p)
        for attempt in range(3):
            if ip.enabled:
                # nearly parallel pairs (sin of the angle below min_sin_angle) get three contacts:
                # at both ends of their overlap and a weighted one at their closest points
                # (see pair_contacts); all others one, at their closest points
                par = np.abs(np.einsum("qi,qi->q", p[pairs[0]], p[pairs[1]])) > np.sqrt(1.0 - ip.min_sin_angle**2)
                npar = int(par.sum())
                ci_p = np.concatenate([pairs[0], pairs[0][par], pairs[0][par]])
                cj_p = np.concatenate([pairs[1], pairs[1][par], pairs[1][par]])
                ps_p = np.concatenate([pairs[2], pairs[2][par], pairs[2][par]])
                mode = np.concatenate([np.where(par, 1, 0), np.full(npar, 2), np.full(npar, 3)]).astype(np.int64)
                m = len(ci_p)
                arr = [np.empty((m, 3)) for _ in range(4)] + [np.empty(m) for _ in range(6)]
                ri, rj, nn, v0, h, cn, ct, fs, wf, wt = arr
                pair_contacts(x, p, U0, Om0, L, ci_p, cj_p, ps_p, mode, size, per.astype(np.int64), off,
                              hl, a, ip.min_sin_angle,
                              K, ip.delta_lub, ip.delta_sur, ip.contact_stiffness, dt,
                              ip.stick_resistance, ip.friction, ri, rj, nn, h, v0, cn, ct, fs, wf, wt)
                wc = wall_contacts(x, p, U0, Om0, flow.walls(t), hl, a, K, ip.delta_lub, ip.delta_sur,
                                   ip.contact_stiffness, dt, ip.stick_resistance, ip.wall_friction)
                act = (h < ip.delta_lub) & (wt > 0.0)
                far = (h >= ip.delta_lub) & np.isfinite(h) & (mode <= 1)
                far_pairs = (ci_p[far], cj_p[far], ri[far], rj[far], nn[far], v0[far], h[far])
                h_seen = min(h.min(initial=np.inf), wc[3].min(initial=np.inf))
                ci = np.concatenate([ci_p[act], wc[0]])
                cj = np.concatenate([cj_p[act], np.full(len(wc[0]), -1, np.int64)])
                ri = np.concatenate([ri[act], wc[1]])
                rj = np.concatenate([rj[act], np.zeros_like(wc[1])])
                nn = np.concatenate([nn[act], wc[2]])
                h = np.concatenate([h[act], wc[3]])
                v0 = np.concatenate([v0[act], wc[4]])
                cn = np.concatenate([cn[act], wc[5]])
                ct = np.concatenate([ct[act], wc[6]])
                fs = np.concatenate([fs[act], wc[7]])
                wf = np.concatenate([wf[act], wc[8]])
                wt = np.concatenate([wt[act], np.ones(len(wc[0]))])
                muc = np.concatenate([np.full(act.sum(), ip.friction), np.full(len(wc[0]), ip.wall_friction)])
            else:
                far_pairs = None
                ci = cj = empty_i
                ri = rj = nn = v0 = np.empty((0, 3))
                h = cn = ct = fs = wf = wt = muc = np.empty(0)
                h_seen = np.inf
            joint = np.zeros(len(ci), bool)
            if chain is not None:
                # joints enter as isotropic resistances that never slip and never limit the step
                jc = chain.joints(x, xu, p, U0, Om0, L, dt)
                m = len(jc[0])
                ci, cj = np.concatenate([ci, jc[0]]), np.concatenate([cj, jc[1]])
                ri, rj = np.concatenate([ri, jc[2]]), np.concatenate([rj, jc[3]])
                nn, v0 = np.concatenate([nn, jc[4]]), np.concatenate([v0, jc[5]])
                cn, ct = np.concatenate([cn, jc[6]]), np.concatenate([ct, jc[6]])
                h = np.concatenate([h, np.full(m, np.inf)])
                fs, wf = np.concatenate([fs, np.zeros(m)]), np.concatenate([wf, np.zeros(m)])
                muc = np.concatenate([muc, np.zeros(m)])
                wt = np.concatenate([wt, np.ones(m)])
                joint = np.concatenate([joint, np.ones(m, bool)])
            # films (lubrication regime at the start of the step): resistance at the end-of-step gap
            film = (h >= ip.delta_sur) & (cn > 0.0) & ~joint if control.implicit_films else np.zeros(len(ci), bool)
            kl = np.where(film, cn / np.maximum(1.0 / np.maximum(h, ip.delta_sur) - 1.0 / ip.delta_lub, 1e-300), 0.0)
            kn_w = wt * ip.contact_stiffness
            cn_expl, fs_expl = cn, fs
            vn_lin = None
            if film.any():
                vn_lin = np.einsum("qi,qi->q", v0 + _contact_velocity(y, ci, cj, ri, rj), nn)
            t2 = clock()
            stats["t_contacts"] += t2 - t1
            slip_all = np.zeros(len(ci), bool)
            f_slip = np.zeros((len(ci), 3))
            for sweep in range(control.friction_sweeps + 1):
                if len(ci) == 0 and not fext.any():
                    y[:] = 0.0
                    break
                if vn_lin is not None:
                    cn, fs = film_linearization(film, h, kl, kn_w, vn_lin, dt, ip.delta_lub, ip.delta_sur,
                                                cn_expl, fs_expl, passive=sweep == control.friction_sweeps)
                fe = fs[:, None] * nn - f_slip
                b = fext.copy()
                contact_rhs(N, ci, cj, ri, rj, nn, cn, ct, v0, fe, b)
                y, its, res = pcg(b, p, zeta, ci, cj, ri, rj, nn, cn, ct, y, control.cg_tol, control.cg_maxiter)
                stats["cg_iterations"] += its
                stats["solves"] += 1
                vrel = v0 + _contact_velocity(y, ci, cj, ri, rj)
                vn = np.einsum("qi,qi->q", vrel, nn)  # also the step control's, below
                if sweep == control.friction_sweeps:
                    break
                moved = False
                if vn_lin is not None:
                    # Newton on the films: re-linearise where the end gap moved by more than film_tol
                    h1 = np.maximum(h + np.minimum(vn_lin, 0.0) * dt, ip.delta_sur)
                    off_lin = film & (np.abs(np.minimum(vn, 0.0) - np.minimum(vn_lin, 0.0)) * dt
                                      > control.film_tol * h1)
                    moved = bool(off_lin.any())
                    stats["film_updates"] += int(off_lin.sum())
                    vn_lin = vn
                slip = np.zeros(len(ci), bool)
                if np.any((ct > 0) & ~joint):
                    vt = vrel - vn[:, None] * nn
                    vtn = np.linalg.norm(vt, axis=1)
                    fn = np.maximum(fs - np.where(h < ip.delta_sur, wt * ip.contact_stiffness * dt, 0.0) * vn, 0.0)
                    slip = (ct > 0) & ~joint & (ct * vtn > wf * muc * fn)
                if not slip.any() and not moved:
                    break
                if slip.any():
                    stats["slips"] += int(slip.sum())
                    tdir = vt[slip] / np.maximum(vtn[slip], 1e-300)[:, None]
                    f_slip[slip] = (wf * muc * fn)[slip][:, None] * tdir
                    slip_all |= slip
                    ct = np.where(slip, 0.0, ct)
            t3 = clock()
            stats["t_solve"] += t3 - t2
            t1 = t3
            # step size from the gap closure and the disturbance motion
            dt_lim, limit = np.inf, None
            if len(ci):
                appr = vn < 0
                if appr.any():
                    lim = control.gap_fraction * np.maximum(h[appr], ip.delta_sur) / -vn[appr]
                    q = int(np.argmin(lim))
                    dt_lim = lim[q]
                    limit = "limit_film" if h[appr][q] >= ip.delta_sur else "limit_contact"
            if far_pairs is not None:
                # pairs and fiber ends beyond the lubrication cut-off must not close through it in one step
                lim = _far_limit(y, far_pairs, x, p, U0, Om0, flow.walls(t), hl, a, ip.delta_lub, control.gap_fraction)
                if lim < dt_lim:
                    dt_lim, limit = lim, "limit_far"
            move = np.linalg.norm(y[:, :3], axis=1) + hl * np.linalg.norm(y[:, 3:], axis=1)
            if move.max(initial=0.0) > 0 and max_move * d / move.max() < dt_lim:
                dt_lim, limit = max_move * d / move.max(), "limit_move"
            dt_new = max(min(dt, dt_lim), dt_min)
            if dt_new >= 0.8 * dt:
                dt_want = max(min(dt_want, dt_lim), dt_min)
                if dt_lim < dt_nom:
                    stats[limit] += 1
                break
            dt = dt_want = dt_new
            stats["dt_limited"] += 1
        min_gap[k_out] = min(min_gap[k_out], h_seen)
        t4 = clock()
        key = round(dt / dt_nom, 12)
        if key not in prop_cache:
            if len(prop_cache) > 64:
                prop_cache.clear()
            prop_cache[key] = propagator(L, xi, dt)
        Ex, Ep = prop_cache[key]
        x = x @ Ex.T + dt * (y[:, :3] if chain is None else y[:, :3] + corr)
        p = p @ Ep.T + dt * np.cross(y[:, 3:], p)
        p /= np.linalg.norm(p, axis=1)[:, None]
        disp += dt * move
        t += dt
        x = flow.wrap(x, t)
        stats["steps"] += 1
        if on_step is not None:
            on_step(t, x, p, stats)
        stats["t_update"] += clock() - t4
        if t >= t_out[k_out] - 1e-12 * max(t_end, 1.0):
            record(k_out, t)
            log.info("DEM t = %.4g s (%d/%d outputs): %d steps (step set by films %d, contacts %d, far pairs %d, "
                     "motion %d), %d PCG iterations in %d solves, smallest gap %.3g d, A11 A22 A33 = %.4f %.4f %.4f",
                     t, k_out, n_out - 1, stats["steps"], stats["limit_film"], stats["limit_contact"],
                     stats["limit_far"], stats["limit_move"], stats["cg_iterations"], stats["solves"],
                     min_gap[k_out] / d, A[k_out, 0, 0], A[k_out, 1, 1], A[k_out, 2, 2])
            k_out += 1
    strain = rate * t_out
    xf, pf = fibers(t)
    res = Result(t=t_out, strain=strain, A=A, A_layers=A_layers, x=xf, p=pf, min_gap=min_gap,
                 stats=stats, snapshots=snaps)
    if chain is not None:
        res.segments = (x, p)
    return res


def _contact_velocity(y, ci, cj, ri, rj):
    """Relative disturbance velocity (M, 3) of the contact points for velocities y (N, 6)."""
    v = y[ci, :3] + np.cross(y[ci, 3:], ri)
    wall = cj < 0
    jj = np.where(wall, 0, cj)
    vj = y[jj, :3] + np.cross(y[jj, 3:], rj)
    return v - np.where(wall[:, None], 0.0, vj)


def _far_limit(y, far_pairs, x, p, U0, Om0, walls, hl, a, dlub, gap_fraction):
    """The longest step (s) in which no listed pair beyond the lubrication cut-off and no fiber
    end beyond it from a wall closes by more than ``gap_fraction`` of its gap, at the velocities
    of this step (background plus disturbance y)."""
    ci, cj, ri, rj, nn, v0, h = far_pairs
    lim = np.inf
    if len(ci):
        vn = np.einsum("qi,qi->q", v0 + _contact_velocity(y, ci, cj, ri, rj), nn)
        appr = vn < 0
        if appr.any():
            lim = np.min(gap_fraction * h[appr] / -vn[appr])
    for nrm, pt, vel in walls:
        for sgn in (-1.0, 1.0):
            r = sgn * hl * p
            gap = (x + r - pt) @ nrm - a
            vn = (U0 + y[:, :3] + np.cross(Om0 + y[:, 3:], r) - vel) @ nrm
            appr = (gap >= dlub) & (vn < 0)
            if appr.any():
                lim = min(lim, np.min(gap_fraction * gap[appr] / -vn[appr]))
    return lim
