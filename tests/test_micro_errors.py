"""Bad input to moldfiber.solvers.dem raises ValueError naming the parameter."""

import numpy as np
import pytest

from moldfiber.solvers.dem import (
    FiberSpec,
    InteractionParams,
    PlanarElongation,
    SimpleShear,
    StepControl,
    Unbounded,
    generate_rve,
    simulate,
)


@pytest.mark.parametrize("kwargs, match", [
    (dict(length=-1.0), "FiberSpec.length"),
    (dict(length=1e-5, diameter=2e-5), "must exceed the diameter"),
    (dict(aspect_model="jeffery"), "aspect_model"),
    (dict(n_segments=3), "youngs_modulus"),
    (dict(n_segments=20, youngs_modulus=7e10), "longer than 2 d"),
    (dict(n_segments=0), "n_segments"),
])
def test_fiber_spec_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FiberSpec(**kwargs)


def test_interaction_and_control_errors():
    with pytest.raises(ValueError, match="friction"):
        InteractionParams(friction=-0.1)
    with pytest.raises(ValueError, match="delta_sur"):
        InteractionParams(delta_sur=1e-6, delta_lub=1e-7)
    with pytest.raises(ValueError, match="max_strain"):
        StepControl(max_strain=0.0)
    with pytest.raises(ValueError, match="dt_growth must be >= 1"):
        StepControl(dt_growth=0.9)
    with pytest.raises(ValueError, match="StepControl.film_tol must be > 0"):
        StepControl(film_tol=0.0)
    with pytest.raises(ValueError, match="StepControl.max_dt must be None or > 0"):
        StepControl(max_dt=-1.0)
    with pytest.raises(ValueError, match="StepControl.max_move must be None or > 0"):
        StepControl(max_move=0.0)


def test_flow_errors():
    with pytest.raises(ValueError, match="SimpleShear.rate"):
        SimpleShear(rate=0.0, size=(1, 1, 1))
    with pytest.raises(ValueError, match="PlanarElongation.size"):
        PlanarElongation(rate=1.0, size=(1, -1, 1))
    with pytest.raises(ValueError, match="Unbounded.L"):
        Unbounded(L=np.zeros(3))


def test_simulate_and_rve_errors():
    f = FiberSpec()
    flow = Unbounded(L=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="unit vectors"):
        simulate([[0, 0, 0]], [[2.0, 0, 0]], fiber=f, flow=flow, viscosity=1.0, t_end=1.0)
    with pytest.raises(ValueError, match="shape"):
        simulate([[0, 0]], [[1.0, 0]], fiber=f, flow=flow, viscosity=1.0, t_end=1.0)
    with pytest.raises(ValueError, match="viscosity"):
        simulate([[0, 0, 0]], [[1.0, 0, 0]], fiber=f, flow=flow, viscosity=0.0, t_end=1.0)
    with pytest.raises(ValueError, match="volume_fraction"):
        generate_rve(fiber=f, size=(1e-3,) * 3, volume_fraction=0.7, A=np.eye(3) / 3)
