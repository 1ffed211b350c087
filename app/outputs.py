"""The app's output folders: see :func:`arm_nav_env.files.output_folder` (the baselines use it too)."""

from arm_nav_env.files import (
    OutputBusyError,
    OutputExistsError,
    OutputPathError,
    check_output_folder,
    output_folder,
)

__all__ = ["OutputBusyError", "OutputExistsError", "OutputPathError", "check_output_folder", "output_folder"]
