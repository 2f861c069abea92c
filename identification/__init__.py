"""The robot and its dynamic model in regressor form, (1)–(6) of the paper.

Robot descriptions (built-in catalog, user TOML and URDF files), the CasADi symbolic inverse
dynamics (rigid and elastic-joint), M, C, G, friction, standard and base regressors, base
parameters, evaluated over many samples by compiled C (:mod:`identification.compiled`, built by
:mod:`identification.toolchain`); exciting trajectories (:mod:`identification.fourier`,
:mod:`identification.excitation`), the stacked observation problem
(:mod:`identification.observation`) and least-squares estimation with covariance
(:mod:`identification.least_squares`).
"""

from identification.base_parameters import BaseParameters
from identification.catalog import DEFAULT_ROBOT, catalog_names, catalog_path, load_robot
from identification.dynamics import DynamicModel
from identification.fourier import FourierTrajectory, JointLimits
from identification.robot import Joint, Robot
from identification.robot_file import RobotFileError, read_robot_file
from identification.urdf import UrdfError

__all__ = [
    "DEFAULT_ROBOT",
    "BaseParameters",
    "DynamicModel",
    "FourierTrajectory",
    "Joint",
    "JointLimits",
    "Robot",
    "RobotFileError",
    "UrdfError",
    "catalog_names",
    "catalog_path",
    "load_robot",
    "read_robot_file",
]
