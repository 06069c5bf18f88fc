"""The quarter-car FMUs' variables: name, default, unit and description of each parameter,
state, output and input, written once. The FMU sources (:mod:`fmu_models.quarter_car`,
:mod:`fmu_models.linear_quarter_car`) register them, and the controller side
(:mod:`orftpc_cosim.model.quarter_car`) reads its defaults and units from here: standard
library only, so neither side needs pythonfmu for the other.

Inside an FMU this file sits beside the model's source in ``resources/``.
"""

#: Optional file in the FMU's resources: parameter name -> start value.
START_VALUES = "start_values.json"

#: (name, default, unit, description) of every parameter; the linear plant drops ``Ns``.
PARAMETERS = (
    ("ms", 973.0, "kg", "sprung (body) mass"),
    ("mus", 114.0, "kg", "unsprung (wheel) mass"),
    ("ks", 42720.0, "N/m", "linear suspension stiffness"),
    ("cs", 1095.0, "N.s/m", "suspension damping"),
    ("kus", 101115.0, "N/m", "tire stiffness"),
    ("cus", 14.6, "N.s/m", "tire damping"),
    ("Ns", 2.0e5, "N/m3", "cubic suspension stiffness"),
    ("max_substep", 5.0e-4, "s", "longest RK4 sub-step inside one communication step"),
)
STATES = (
    ("x1", "m", "tire deflection zus - z0"),
    ("x2", "m/s", "unsprung mass velocity"),
    ("x3", "m", "suspension stroke zs - zus"),
    ("x4", "m/s", "sprung mass (body) velocity"),
)
OUTPUTS = (
    ("body_acc", "m/s2", "body acceleration x4'"),
    ("tire_force", "N", "dynamic tire force kus*x1 + cus*(x2 - w)"),
)
INPUTS = (
    ("u", "N", "actuator force"),
    ("w", "m/s", "road velocity z0'"),
)
