"""Floor 2, solvers: time loops and linear algebra on top of :mod:`moldfiber.physics`.

The one ODE integrator (:mod:`~moldfiber.solvers.ode`), the generalized
Hele-Shaw fill (:mod:`~moldfiber.solvers.hele_shaw`), Stokes
(:mod:`~moldfiber.solvers.stokes`), the orientation transport
(:mod:`~moldfiber.solvers.transport`), the DEM micro-model
(:mod:`~moldfiber.solvers.dem`) and calibration
(:mod:`~moldfiber.solvers.calibrate`).
"""
