"""The result of an experiment design, and the sets of rigs a robust design averages over."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from estimation.errors import DesignError
from estimation.experiment_design.fisher import DESIGN_PARAMETERS, Information
from estimation.experiment_design.plotting import plot_design
from estimation.fitting.settings import check_names
from estimation.results.fit_result import to_parameters
from lfjc_opt.checks import require_positive
from lfjc_opt.io.files import atomic_open, write_csv_rows
from lfjc_opt.io.log import Log
from lfjc_opt.rig.limits import Limits
from lfjc_opt.rig.parameters import Parameters

__all__ = ["Design", "Multisine", "box_rigs"]


@dataclass(frozen=True)
class Multisine:
    """A multisine ``u(t) = Σ_j amplitudes_j cos(2π frequencies_j t + phases_j)``.

    Attributes
    ----------
    frequencies : numpy.ndarray
        (K,) frequencies (Hz).
    amplitudes : numpy.ndarray
        (K,) amplitudes (V).
    phases : numpy.ndarray
        (K,) phases (rad).
    """

    frequencies: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray


@dataclass(frozen=True)
class Design:
    """An optimal experiment: the input to play, what it will tell, and what the rig will do.

    Attributes
    ----------
    log : the input as a `Log` (t in s, vm in V, held over each sample) with the predicted
        noise-free positions xc, x2 (m) of the nominal rig.
    states : (N, 4) predicted states ``[xc, x2, dxc, dx2]`` (m, m/s).
    information : Fisher information and Cramér-Rao bounds on the log's own grid, nominal rig.
    rig_information : the same for every rig of a robust design (empty otherwise).
    envelope : (min, max) of each state and of the spring deflection (m, m/s).
    limits : the limits the design respects.
    criterion, parametrisation, hold : the settings (hold in s).
    multisine : amplitudes and phases of a multisine design (None for holds).
    grid_step, grid_error : step (s) of the grid the information was summed on while optimising,
        and the largest relative difference of a predicted standard deviation from the log's grid.
    shrink : factor (<= 1) the optimiser's input was scaled by so that the states (and a
        multisine's voltage) between the design grid's samples stay within the limits too.
    status, iterations, seconds : IPOPT's status, its iterations, wall time (s) with the build.
    params : the nominal rig.
    """

    log: Log = field(repr=False)
    states: np.ndarray = field(repr=False)
    information: Information
    rig_information: tuple[Information, ...]
    envelope: dict[str, tuple[float, float]]
    limits: Limits
    criterion: str
    parametrisation: str
    hold: float
    multisine: Multisine | None
    grid_step: float
    grid_error: float
    shrink: float
    status: str
    iterations: int
    seconds: float
    params: Parameters = field(repr=False)

    @property
    def t(self) -> np.ndarray:
        """(N,) sample times (s)."""
        return self.log.t

    @property
    def vm(self) -> np.ndarray:
        """(N,) motor voltage (V) to play, held over each sample."""
        return self.log.vm

    @property
    def stderr(self) -> dict[str, float]:
        """Predicted standard deviation of each free parameter (SI units), the Cramér-Rao bound."""
        return self.information.stderr

    @property
    def relative_stderr(self) -> dict[str, float]:
        """Predicted standard deviation of each free parameter over its nominal value."""
        return self.information.relative_stderr

    def to_csv(self, path: str | Path) -> None:
        """Write the input to `path` as a CSV that lab software can play back: header ``t,vm``,
        one row per sample (s, V), written atomically (``lfjc_opt.io.files.atomic_open``).

        Parameters
        ----------
        path : str or pathlib.Path
            The file to write; its name must end in ``.csv``.

        Raises
        ------
        DesignError
            When `path` does not end in ``.csv``.
        """
        path = Path(path)
        if path.suffix.lower() != ".csv":
            raise DesignError(f"the playback file must end in .csv, got {str(path)!r}")
        with atomic_open(path, "w", newline="") as fh:
            fh.write("t,vm\n")
            write_csv_rows(fh, np.column_stack([self.t, self.vm]))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: settings, limits, IPOPT's outcome, the bounds and the envelope.

        Returns
        -------
        dict
            The design's settings and outcome, then :meth:`Information.to_dict`'s entries (SI units).
        """
        out = {"criterion": self.criterion, "parametrisation": self.parametrisation, "hold": self.hold,
               "duration": float(self.t[-1] - self.t[0]), "Ts": self.log.Ts, "limits": dataclasses.asdict(self.limits),
               "status": self.status, "iterations": self.iterations, "seconds": self.seconds,
               "grid_step": self.grid_step, "grid_error": self.grid_error, "shrink": self.shrink,
               "envelope": {k: list(v) for k, v in self.envelope.items()},
               "peak_voltage": float(np.max(np.abs(self.vm))),
               "nominal": self.information.nominal, **self.information.to_dict()}
        if self.rig_information:
            out["robust_worst_relative_stderr"] = max(i.worst_relative_stderr for i in self.rig_information)
        if self.multisine is not None:
            out["multisine"] = {k: getattr(self.multisine, k).tolist() for k in ("frequencies", "amplitudes", "phases")}
        return out

    def plot(self, axes: Any = None, compared: Mapping[str, Information] | None = None) -> Any:
        """Voltage (V), positions (mm) and spring deflection (mm) against time (s), with the
        limits (``estimation.experiment_design.plotting.plot_design``).

        Parameters
        ----------
        axes : sequence of matplotlib.axes.Axes or None
            Three Axes (four with `compared`) to draw into; a new figure when None.
        compared : Mapping of str to Information, or None
            Per label, another input's :class:`Information` under the same limits: adds a bar
            panel of the predicted relative standard deviations.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.
        """
        return plot_design(self, compared, axes)


def box_rigs(params: Parameters, free: tuple[str, ...] = ("Ks", "Beq1", "Beq2"), spread: float = 0.2) -> list[Parameters]:
    """The 2^p corners of the box ``theta_nom (1 ± spread)`` over the parameters `free` of the rig
    `params` (the rigs a robust design is made for).

    Parameters
    ----------
    params : Parameters
        The nominal rig.
    free : tuple of str
        The p parameters varied.
    spread : float
        Relative half-width of the box, in (0, 1).

    Returns
    -------
    list of Parameters
        The 2^p rigs.

    Raises
    ------
    DesignError
        An unknown parameter, or a spread outside (0, 1).
    """
    free = check_names("free", free, DESIGN_PARAMETERS, DesignError, empty=False)
    if not 0.0 < require_positive("spread", spread, DesignError) < 1.0:
        raise DesignError(f"spread must be a fraction in (0, 1), got {spread!r}")
    nominal = {n: float(getattr(params, n)) for n in free}
    return [to_parameters(params, {n: nominal[n] * (1 + s * spread) for n, s in zip(free, signs)})
            for signs in itertools.product((-1.0, 1.0), repeat=len(free))]
