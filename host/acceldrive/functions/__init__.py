"""Function-based control (thesis 3.2-3.4, 4.2-4.6): functions, layers, function sets.

    from acceldrive.functions import FunctionSet, RigidCoupling, Grasp, VelocityLimit, ...
    fs = FunctionSet([...], n_joints=4, inertia_n=[2, 2, 2, 2])
    acc_ref_rad_s2 = fs.step(pos, vel, force, t_s, dt_s)   # joint acceleration references (4.31)

See ``function`` (function modes and controllers), ``layers`` (fT_a, aT_v, vT_r, 4.30),
``functionset`` (selection, rank conditions 4.16/4.17/4.32, reconfiguration 4.6.5,
smooth changeover) and ``matrices`` (Hadamard and scaling matrices 3.1-3.9, the seed's
matrices 4.18-4.23 and 4.38-4.50).
"""

from .function import (
    FUNCTION_TYPES,
    Activity,
    CoordState,
    FreeMotion,
    FrictionCompensation,
    Function,
    Grasp,
    InertiaManipulation,
    Kind,
    Layer,
    LimitContext,
    LimitFunction,
    PositionLimit,
    RigidCoupling,
    SpringCoupling,
    TorqueLimit,
    VelocityControl,
    VelocityLimit,
)
from .functionset import (
    Event,
    FunctionSet,
    FunctionSetError,
    SetStats,
    SingularConfigurationError,
    function_from_dict,
    load_function_set,
)
from .layers import Layers, LayerState

__all__ = [
    "FUNCTION_TYPES", "Activity", "CoordState", "FreeMotion", "FrictionCompensation", "Function", "Grasp",
    "InertiaManipulation", "Kind", "Layer", "LimitContext", "LimitFunction", "PositionLimit", "RigidCoupling",
    "SpringCoupling", "TorqueLimit", "VelocityControl", "VelocityLimit", "Event", "FunctionSet", "FunctionSetError",
    "SetStats", "SingularConfigurationError", "function_from_dict", "load_function_set", "Layers", "LayerState",
]
