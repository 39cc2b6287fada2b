"""The robot's inertial and friction parameters from recorded runs (no ROS).

- :mod:`~isoglide_ros.identification.regressor`: the model linear in its parameters, the
  base parameters;
- :mod:`~isoglide_ros.identification.samples`: the filtered equations of a run;
- :mod:`~isoglide_ros.identification.least_squares`: the weighted fit of the base parameters;
- :mod:`~isoglide_ros.identification.fit`: all of it, the identified robot;
- :mod:`~isoglide_ros.identification.params_file`: the identified parameter file;
- :mod:`~isoglide_ros.identification.physical_parameters`: a physical robot for the fit;
- :mod:`~isoglide_ros.identification.excitation`: excitation trajectories;
- :mod:`~isoglide_ros.identification.noise`: the noise floor apart from the fit, the misfit
  test;
- :mod:`~isoglide_ros.identification.gravity`: the mounting's tilt, fitted with the masses;
- :mod:`~isoglide_ros.identification.validation`: the identified file on held-out runs;
- :mod:`~isoglide_ros.identification.report`: the report, text and plot.

The package re-exports its modules' public names but two, which are the names of their
modules too: the functions ``least_squares.fit`` and ``regressor.regressor`` are imported
from their modules (tuning constants and defaults stay in their modules too). A module is imported
when one of its names is first used: scipy's optimizers and filters take half a second.
"""

from typing import TYPE_CHECKING

from isoglide_ros.lazy import lazy_exports

if TYPE_CHECKING:
    from isoglide_ros.identification.excitation import (
        FourierExcitation, arm_cosines, design_excitation, joint_trajectory,
        joint_trajectory_yaml, write_joint_trajectory)
    from isoglide_ros.identification.fit import (
        Identification, identify, recorded_noise, relative_std)
    from isoglide_ros.identification.gravity import GravityFit, fit_with_gravity
    from isoglide_ros.identification.least_squares import Fit
    from isoglide_ros.identification.noise import (
        Misfit, NoiseFloor, friction_noise, misfit_tests, noise_floor)
    from isoglide_ros.identification.params_file import write_params_file
    from isoglide_ros.identification.physical_parameters import (
        minimum_change, params_from_barycentric, physical_parameters, physical_violations,
        scales)
    from isoglide_ros.identification.regressor import (
        FIRST_ARM, FIRST_FRICTION, PARAMETER_NAMES, PLATFORM, BaseParameters, barycentric,
        base_parameters, columns, constants_map, friction_columns, lagrange_columns,
        lenient_check, unit)
    from isoglide_ros.identification.report import plot_forces, report_text
    from isoglide_ros.identification.samples import (
        RecordedRun, Samples, Segment, combine, prepare, recorded_pieces, segments)
    from isoglide_ros.identification.validation import Validation, validate

__all__ = [
    'FourierExcitation', 'arm_cosines', 'design_excitation', 'joint_trajectory',
    'joint_trajectory_yaml', 'write_joint_trajectory',
    'Fit', 'Identification', 'RecordedRun', 'Samples', 'Segment', 'combine', 'identify',
    'prepare', 'recorded_noise', 'recorded_pieces', 'relative_std', 'segments',
    'write_params_file',
    'GravityFit', 'fit_with_gravity',
    'Misfit', 'NoiseFloor', 'friction_noise', 'misfit_tests', 'noise_floor',
    'minimum_change', 'params_from_barycentric', 'physical_parameters', 'physical_violations',
    'scales',
    'FIRST_ARM', 'FIRST_FRICTION', 'PARAMETER_NAMES', 'PLATFORM', 'BaseParameters',
    'barycentric', 'base_parameters', 'columns', 'constants_map', 'friction_columns',
    'lagrange_columns', 'lenient_check', 'unit',
    'plot_forces', 'report_text',
    'Validation', 'validate',
]

# where each name comes from (ruff checks __all__ against the imports above, this against
# __all__)
_EXPORTS = {
    'excitation': ('FourierExcitation', 'arm_cosines', 'design_excitation', 'joint_trajectory',
                   'joint_trajectory_yaml', 'write_joint_trajectory'),
    'fit': ('Identification', 'identify', 'recorded_noise', 'relative_std'),
    'gravity': ('GravityFit', 'fit_with_gravity'),
    'least_squares': ('Fit',),
    'params_file': ('write_params_file',),
    'noise': ('Misfit', 'NoiseFloor', 'friction_noise', 'misfit_tests', 'noise_floor'),
    'physical_parameters': ('minimum_change', 'params_from_barycentric',
                            'physical_parameters', 'physical_violations', 'scales'),
    'regressor': ('FIRST_ARM', 'FIRST_FRICTION', 'PARAMETER_NAMES', 'PLATFORM',
                  'BaseParameters', 'barycentric', 'base_parameters', 'columns',
                  'constants_map', 'friction_columns', 'lagrange_columns', 'lenient_check',
                  'unit'),
    'report': ('plot_forces', 'report_text'),
    'samples': ('RecordedRun', 'Samples', 'Segment', 'combine', 'prepare', 'recorded_pieces',
                'segments'),
    'validation': ('Validation', 'validate'),
}
if not TYPE_CHECKING:   # (the type checker reads the imports above instead)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__)
