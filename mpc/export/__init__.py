"""The MPC exported as a self-contained C99 library for a real-time target (QUARC/Simulink,
a microcontroller): `generate` (``export_c``: the .c/.h, Makefile, README, S-function from
`templates/`), `data` (what is exported of the controller and its Kalman filter), `cformat`
(exact hexadecimal-float constants), `sources` (DAQP's C sources from its PyPI sdist) and
`binding` (build, load through ctypes, run in ``simulate_closed_loop``)."""

from mpc.export.binding import CController, ExportedLibrary, MeasurementTap, build, compiler, object_sizes
from mpc.export.generate import ExportedFiles, export_c

__all__ = ["export_c", "ExportedFiles", "build", "compiler", "object_sizes", "ExportedLibrary", "CController", "MeasurementTap"]
