"""Drive interface: robot description (TOML) and the cyclic host loop over python-can buses.

    from acceldrive.drive import load_robot, DriveInterface
    robot = load_robot("robot.toml")
    di = DriveInterface({"main": bus}, robot, clock=clock)   # buses are handed in, never opened here
    di.start()                                                # discover, versions, parameters, enable
    di.run(controller, n_cycles=1000)                         # controller(JointStates) -> acc refs (rad/s^2)
    # robots with [[sensor]] tables: JointStates.sensors (SensorStates) carries force plates and IMUs
"""

from .interface import (
    Clock,
    DriveError,
    DriveFault,
    DriveInfo,
    DriveInterface,
    DriveNotFound,
    EnableFailed,
    JointStates,
    LoopStats,
    ParamRefused,
    SensorStates,
    VersionMismatch,
    WallClock,
)
from .robot import SENSOR_KINDS, BusSpec, JointSpec, RobotDescription, RobotError, SensorSpec, load_robot, robot_from_dict

__all__ = [
    "Clock", "DriveError", "DriveFault", "DriveInfo", "DriveInterface", "DriveNotFound", "EnableFailed",
    "JointStates", "LoopStats", "ParamRefused", "SensorStates", "VersionMismatch", "WallClock", "BusSpec", "JointSpec",
    "RobotDescription", "RobotError", "SENSOR_KINDS", "SensorSpec", "load_robot", "robot_from_dict",
]
