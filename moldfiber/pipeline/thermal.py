"""The ``[thermal]`` and ``[packing]`` tables of a Hele-Shaw case: their solver settings and summary."""

from moldfiber.pipeline.inputs import preset_table

__all__ = ["thermal_settings", "thermal_summary", "check_thermal_temperatures", "MIN_MOLD_K"]


#: Lowest mold temperature (K) taken for Kelvin; below it the value is probably Celsius.
MIN_MOLD_K = 200.0


def _check_temperatures(case, no_flow, src):
    """Melt above the no-flow and the mold temperature, mold above :data:`MIN_MOLD_K`; the errors name
    the values and the likely unit mistake."""
    from moldfiber.pipeline.inputs import KELVIN

    T, Tm = case.process.melt_temperature, case.thermal.mold_temperature
    where = f"case file {case.path}"
    if Tm is not None and Tm < MIN_MOLD_K:
        raise ValueError(f"{where}: [thermal] mold_temperature = {Tm:g} K is below {MIN_MOLD_K:g} K: probably "
                         f"Celsius ({Tm:g} -> {Tm + KELVIN:g} K)")
    if T is None:
        return
    for name, limit in (("no-flow temperature", no_flow), ("mold temperature", Tm)):
        if limit is not None and T <= limit:
            hint = f"; if {T:g} is in Celsius, that is {T + KELVIN:g} K" if T + KELVIN > limit else ""
            raise ValueError(f"{where}: [process] melt_temperature = {T:g} K is at or below the {name} "
                             f"{limit:g} K ({src if name.startswith('no') else '[thermal]'}): the melt would "
                             f"not flow{hint}")


def check_thermal_temperatures(case):
    """The melt temperature against the no-flow temperature of the case's thermal data and the mold's."""
    data, src = preset_table(case, "thermal", case.thermal.material, "[thermal]")
    nf = data.get("no_flow_temperature")
    _check_temperatures(case, float(nf) if isinstance(nf, (int, float)) else None, src)


def thermal_settings(case):
    """(ThermalProcess, PackingSettings) of the case, None where its table is absent."""
    from moldfiber.physics.pvt import make_tait
    from moldfiber.solvers.hele_shaw.energy import ThermalMaterial
    from moldfiber.solvers.hele_shaw.packing import PackingSettings
    from moldfiber.solvers.hele_shaw.thermal_fill import ThermalProcess

    if case.thermal is None:
        return None, None
    th = case.thermal
    data, src = preset_table(case, "thermal", th.material, "[thermal]")
    data.pop("source", None)
    keys = ("density", "heat_capacity", "conductivity", "no_flow_temperature")
    unknown, missing = sorted(set(data) - set(keys)), [k for k in keys if k not in data]
    if unknown or missing:
        raise ValueError(f"thermal data in {src}: unknown key(s) {unknown}, missing {missing}; "
                         f"expected {', '.join(keys)}")
    _check_temperatures(case, float(data["no_flow_temperature"]), src)
    try:
        mat = ThermalMaterial(**{k: float(data[k]) for k in keys})
        proc = ThermalProcess(material=mat, melt_temperature=float(case.process.melt_temperature),
                              mold_temperature=float(th.mold_temperature), htc=float(th.htc),
                              viscous_heating=bool(th.viscous_heating))
    except ValueError as exc:
        raise ValueError(f"case file {case.path} / {src}: {exc}") from exc
    pk = None
    if case.packing is not None:
        pdata, psrc = preset_table(case, "pvt", case.packing.pvt, "[packing]")
        try:
            prof = tuple(tuple(map(float, r)) for r in case.packing.pressure_profile)
            pk = PackingSettings(pressure_profile=prof, pvt=make_tait(pdata, psrc), steps=int(case.packing.steps),
                                 gate_freeze_fraction=float(case.packing.gate_freeze_fraction),
                                 start_substeps=int(case.packing.start_substeps))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"case file {case.path}: [packing]: {exc}") from exc
    return proc, pk


def thermal_summary(res, probes):
    """Energy balance and probe temperatures of a thermal run (JSON-ready)."""
    st = res.thermal
    out = {"energy_balance_fill": {k: float(v) for k, v in st.end_of_fill.items()}}
    if res.packing is not None:
        out["energy_balance_fill_and_packing"] = {k: float(v) for k, v in st.balance(res.fill).items()}
    out["note"] = ("J relative to the mold temperature: stored_change = inflow + dissipation - wall; the residual "
                   "is the scheme's conservation error (round-off in the fill; in packing the volumetric heat "
                   "capacity is held constant while melt is packed in, so the packed melt's heat is not stored)")
    out["mold_temperature_K"] = st.proc.mold_temperature
    out["melt_temperature_K"] = st.proc.melt_temperature
    out["no_flow_temperature_K"] = st.mat.no_flow_temperature
    fz = st.frozen()
    out["probes"] = {name: {"temperature_K": st.T[node].tolist(),
                            "frozen_gap_fraction": float(fz[node] @ st.width / 2.0)}
                     for name, node in probes.items()}
    out["energy_equation_time_s"] = st.wall_s
    return out
