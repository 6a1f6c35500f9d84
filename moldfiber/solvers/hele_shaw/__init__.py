"""Mold filling: generalized Hele-Shaw pressure, control-volume front, gap-wise kinematics.

The fill hands every step to a callback, which is how the orientation
transport plugs in::

    from moldfiber.io.mesh import load_mesh
    from moldfiber.physics.rheology import make_viscosity
    from moldfiber.solvers.hele_shaw import FillSettings, fill

    cav = load_mesh("meshes/plate.py", params={"size": 1e-3})
    visc = make_viscosity({"law": "cross_wlf", ...}, temperature=533.15)

    def on_step(s):            # s: FillStep, valid over [s.time, s.time + s.dt)
        s.u                    # (n_nodes, n_layers, 3) m/s, layer velocities (0 on dry nodes)
        s.L                    # (n_nodes, n_layers, 3, 3) 1/s, L[..., i, j] = du_i/dx_j
        s.mz                   # (n_nodes, n_layers) Manas-Zloczower number (0.5 where L = 0)
        s.filled, s.wet        # (n_nodes,) bool: full nodes; full or partly filled nodes
        s.z                    # (n_nodes, n_layers) m, layer positions in [-h/2, h/2]

    res = fill(cav, visc, flow_rate=2.05e-5, settings=FillSettings(layers=20), callback=on_step)
    res.fill_time              # (n_nodes,) s, when each node filled

Inflow for the transport: ``cav.gate_nodes``. Layer positions relative to
the half gap: ``layer_positions(n_layers)``.

Non-isothermal fills and packing are opt-in (:mod:`.thermal_fill`, :mod:`.packing`)::

    proc = ThermalProcess(material=ThermalMaterial(density=1340.0, heat_capacity=1700.0, conductivity=0.27,
                                                   no_flow_temperature=483.15),
                          melt_temperature=533.15, mold_temperature=353.15)
    pack = PackingSettings(pressure_profile=((0.0, 5e7), (4.0, 5e7)), pvt=make_tait(data["pvt"]))
    res = fill(cav, visc, flow_rate=2.05e-5, thermal=proc, packing=pack, callback=on_step)
    s.temperature, s.frozen    # (n_nodes, n_layers) K and bool, in every FillStep of a thermal fill
    res.thermal.end_of_fill    # energy balance of the fill, J; res.packing: the packing history
"""

from moldfiber.solvers.hele_shaw.gapwise import layer_kinematics, layer_positions
from moldfiber.solvers.hele_shaw.fluidity import fluidity, stress_integrals
from moldfiber.solvers.hele_shaw.energy import ThermalMaterial
from moldfiber.solvers.hele_shaw.packing import PackingSettings
from moldfiber.solvers.hele_shaw.solver import FillResult, FillSettings, FillStep, fill
from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess

__all__ = ["fill", "FillSettings", "FillStep", "FillResult", "layer_positions", "layer_kinematics",
           "fluidity", "stress_integrals", "ThermalMaterial", "ThermalProcess", "PackingSettings"]
