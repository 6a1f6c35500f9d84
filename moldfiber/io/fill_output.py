"""Frames of a fill for ParaView and the through-thickness Mz at probe positions."""

import numpy as np

from moldfiber.io.vtk import PvdSeries

__all__ = ["FrameWriter", "probe_nodes"]


def probe_nodes(cavity, extra=None) -> dict:
    """Named probe positions -> nearest mesh node: the mesh's physical points plus ``extra`` (m)."""
    pts = {**cavity.points, **{k: np.asarray(v, dtype=float) for k, v in (extra or {}).items()}}
    p = cavity.mesh.p
    out = {}
    for name, xy in pts.items():
        if xy.shape != (2,):
            raise ValueError(f"probe {name!r} must be [x, y] in m, got {xy.tolist()}")
        out[name] = int(np.argmin((p[0] - xy[0]) ** 2 + (p[1] - xy[1]) ** 2))
    return out


class FrameWriter:
    """Fill-step callback that writes VTK frames at even steps of filled volume and samples probes.

    Parameters
    ----------
    pvd : Path
        The ``.pvd`` file of the series.
    cavity : moldfiber.io.mesh.CavityMesh
    output : moldfiber.pipeline.case.OutputConfig
        ``frames`` and ``vtk_layers``.
    probes : dict of str -> int
        Probe name -> node.
    """

    def __init__(self, pvd, cavity, output, probes):
        self.cavity, self.frames, self.layers = cavity, int(output.frames), bool(output.vtk_layers)
        self.series = PvdSeries(pvd) if self.frames > 0 else None
        self.V = cavity.nodal_volumes()
        self.first_full = np.full(cavity.n_nodes, np.nan)
        self.next_frame = 1
        self.probes = probes
        self.probe_data = {}
        self.last = None

    def __call__(self, s):
        self.first_full[s.filled & np.isnan(self.first_full)] = s.time
        for name, node in self.probes.items():
            if name not in self.probe_data and s.filled[node] and s.mz is not None:
                self.probe_data[name] = dict(
                    node=node, xy_m=self.cavity.mesh.p[:, node].tolist(), time_s=s.time,
                    z_over_h=(0.5 * s.z[node] / s.z[node].max()).tolist() if s.z[node].max() > 0 else [],
                    mz=s.mz[node].tolist(), shear_rate_avg=float(s.shear_rate_avg[node]))
        self.last = s
        frac = float(s.fill @ self.V) / self.V.sum()
        if self.series is not None and frac >= self.next_frame / self.frames and self.next_frame < self.frames:
            self._write(s, self.first_full)
            self.next_frame = int(frac * self.frames) + 1

    def finish(self, res, **extra):
        """Write the final frame (final fill and fill time, fields of the last step, ``extra`` nodal fields)."""
        if self.series is not None and self.last is not None:
            self._write(self.last, res.fill_time, fill=res.fill, time=self.last.time + self.last.dt, extra=extra)

    def probe_summary(self) -> dict:
        """Through-thickness Mz at each probe when its node first fills (as the seed's Fig. 14b)."""
        return {k: self.probe_data.get(k, dict(node=v, filled=False)) for k, v in self.probes.items()}

    def _write(self, s, fill_time, *, fill=None, time=None, extra=None):
        c = self.cavity
        pd = {"fill_fraction": s.fill if fill is None else fill,
              "fill_time": np.where(np.isnan(fill_time), -1.0, fill_time),
              "pressure": s.pressure, "shear_rate_gap_avg": s.shear_rate_avg,
              "flow_per_width": np.column_stack([s.q, np.zeros(len(s.q))])}
        if s.mz is not None:
            mid = s.u.shape[1] // 2
            pd["velocity_mid"] = s.u[:, mid]
            pd["mz_gap_mean"] = s.mz.mean(axis=1)
            if self.layers:
                for k in range(s.u.shape[1]):
                    pd[f"velocity_layer_{k:02d}"] = s.u[:, k]
                    pd[f"mz_layer_{k:02d}"] = s.mz[:, k]
        pd.update(extra or {})
        cd = {"thickness": c.thickness, "region": c.region}
        self.series.add(s.time if time is None else time, c.mesh.p.T, c.mesh.t.T, point_data=pd, cell_data=cd)
