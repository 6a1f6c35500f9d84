"""Floor 1, physics: pure functions on arrays, no files and no configuration.

Tensors and the six-component order (:mod:`~moldfiber.physics.tensors`),
closures, orientation kinetics models and their batched kernels, the flow
type (Manas-Zloczower number), viscosity laws and pvT.
"""
