"""The result of a Monte-Carlo robustness study: per-rig figures, quantiles, the worst rigs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfjc_opt.rig.parameters import Parameters
from mpc.errors import MPCError

__all__ = ["RobustnessResult"]

#: Quantiles of the summary: name -> probability (``worst`` is the largest value).
QUANTILES: dict[str, float] = {"median": 0.5, "p95": 0.95, "worst": 1.0}
#: Metrics that depend on the machine's timing and load (left out of comparisons across
#: executors and runs, and printed apart from the table).
TIMING_METRICS = ("late_steps",)


@dataclass(frozen=True)
class RobustnessResult:
    """Every rig's runs and what they add up to.

    Attributes
    ----------
    samples : one :class:`mpc.robustness.study.SampleResult` per rig, in the rigs' order.
    nominal : the rig the controllers were built on.
    scenario : the :class:`mpc.robustness.study.Scenario` run.
    settings : the :class:`mpc.robustness.study.RobustnessSettings` used.
    metrics : metric name -> unit, in order.
    controllers : controller labels, in order.
    seconds : wall time of the study (s).
    workers : how many items the executor ran at once.
    executor : the executor's class name.
    """

    samples: tuple[Any, ...]
    nominal: Parameters = field(repr=False)
    scenario: Any
    settings: Any = field(repr=False)
    metrics: dict[str, str] = field(repr=False)
    controllers: tuple[str, ...]
    seconds: float = 0.0
    workers: int = 1
    executor: str = ""

    @property
    def ok(self) -> tuple[Any, ...]:
        """The samples whose runs completed (status ``"ok"``)."""
        return tuple(s for s in self.samples if s.status == "ok")

    def counts(self) -> dict[str, int]:
        """Number of samples per status, and of unstable runs per controller.

        Returns
        -------
        dict of str to int
            ``ok``, ``nonphysical``, ``error``, ``worker lost`` (and any other status), then
            ``unstable <label>`` for each controller.
        """
        out = {status: 0 for status in ("ok", "nonphysical", "error", "worker lost")}
        for s in self.samples:
            out[s.status] = out.get(s.status, 0) + 1
        for label in self.controllers:
            out[f"unstable {label}"] = int(sum(s.metrics[label]["unstable"] for s in self.ok))
        return out

    def values(self, controller: str, metric: str) -> np.ndarray:
        """(k,) values of `metric` for `controller` over the ok samples, in the rigs' order.

        Parameters
        ----------
        controller : str
            A controller's label (e.g. ``"MPC"``).
        metric : str
            A metric's name (a key of `metrics`).

        Returns
        -------
        numpy.ndarray, shape (k,)
            The metric (its unit) for each of the k ok samples.

        Raises
        ------
        MPCError
            An unknown controller or metric (the message lists the valid ones).
        """
        if controller not in self.controllers:
            raise MPCError(f"unknown controller {controller!r}; valid: {', '.join(self.controllers)}")
        if metric not in self.metrics:
            raise MPCError(f"unknown metric {metric!r}; valid: {', '.join(self.metrics)}")
        return np.array([s.metrics[controller][metric] for s in self.ok], dtype=float)

    def plot(self, axes: Any = None) -> Any:
        """The study's histograms and trajectory fans (:func:`mpc.robustness.plotting.plot_robustness`).

        Parameters
        ----------
        axes : numpy.ndarray of matplotlib.axes.Axes, shape (2, 3), or None
            The Axes to draw into; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn into.

        Raises
        ------
        EmptyResultError
            When no rig of the study ran to the end (nothing to draw).
        """
        from mpc.robustness.plotting import plot_robustness  # noqa: PLC0415  (it imports this module)

        return plot_robustness(self, axes)

    def summary(self, timing: bool = True) -> dict[str, dict[str, dict[str, float]]]:
        """controller -> metric -> {median, p95, worst} over the ok samples (NaN when none).

        Quantiles are order statistics (``inverted_cdf``: each is one rig's value, so an
        unsettled run's ``inf`` stays ``inf``); `timing` False leaves out ``TIMING_METRICS``.

        Parameters
        ----------
        timing : bool
            Whether to include the timing metrics.

        Returns
        -------
        dict
            Controller label to metric to ``{"median", "p95", "worst"}`` (the metric's units).
        """
        out: dict[str, dict[str, dict[str, float]]] = {}
        for label in self.controllers:
            out[label] = {}
            for metric in self.metrics:
                if not timing and metric in TIMING_METRICS:
                    continue
                v = self.values(label, metric)
                out[label][metric] = {name: float(np.quantile(v, q, method="inverted_cdf")) if v.size else float("nan")
                                      for name, q in QUANTILES.items()}
        return out

    def worst(self, metric: str, controller: str = "MPC", k: int = 3) -> list[dict[str, Any]]:
        """The `k` ok samples with the largest `metric` for `controller` (ties: lower index
        first).

        Parameters
        ----------
        metric : str
            A metric's name (a key of `metrics`).
        controller : str
            A controller's label.
        k : int
            How many samples.

        Returns
        -------
        list of dict
            ``{"index", "value", "values"}`` for each, worst first, with the rig's varied
            quantities.

        Raises
        ------
        MPCError
            An unknown controller or metric (from :meth:`values`).
        """
        v = self.values(controller, metric)
        order = np.lexsort((np.arange(v.size), -np.nan_to_num(v, nan=-np.inf, posinf=np.finfo(float).max)))
        ok = self.ok
        return [{"index": ok[j].index, "value": float(v[j]), "values": dict(ok[j].values)} for j in order[:k]]

    def failures(self) -> list[dict[str, Any]]:
        """The samples that are not ok.

        Returns
        -------
        list of dict
            ``{"index", "status", "message", "values"}`` for each, in the samples' order.
        """
        return [{"index": s.index, "status": s.status, "message": s.message, "values": dict(s.values)}
                for s in self.samples if s.status != "ok"]

    def to_dict(self, samples: bool = False) -> dict[str, Any]:
        """JSON-ready summary: counts, quantiles, units, the worst rig per MPC metric, failures,
        the scenario and timing; with `samples`, every rig's values and metrics too.

        Parameters
        ----------
        samples : bool
            Whether to add every rig's values and metrics (``"samples"``).

        Returns
        -------
        dict
            Plain JSON types.
        """
        out: dict[str, Any] = {
            "n": len(self.samples), "counts": self.counts(), "summary": self.summary(), "units": dict(self.metrics),
            "worst_rigs": {m: self.worst(m, self.controllers[0], 1) for m in self.metrics if self.ok},
            "failures": self.failures(), "scenario": dict(vars(self.scenario)), "seconds": self.seconds,
            "workers": self.workers, "executor": self.executor,
            "simulated_seconds_per_second": self.throughput, "cpu_seconds": self.cpu_seconds,
        }
        if samples:
            out["samples"] = [{"index": s.index, "status": s.status, "message": s.message, "values": s.values,
                               "metrics": s.metrics} for s in self.samples]
        return out

    @property
    def cpu_seconds(self) -> float:
        """CPU time the workers spent on the rigs' runs (s), summed over the ok samples."""
        return float(sum(s.cpu_seconds for s in self.ok))

    @property
    def throughput(self) -> float:
        """Closed-loop seconds simulated per wall second (every controller's runs counted)."""
        simulated = len(self.ok) * len(self.controllers) * float(self.scenario.duration)
        return simulated / self.seconds if self.seconds > 0 else float("nan")

    def csv_rows(self) -> list[list[Any]]:
        """The per-rig table: a header row, then one row per sample (index, status, message,
        the varied quantities, then ``<controller>:<metric>`` for every controller and metric).

        Returns
        -------
        list of list
            The header row, then one row per sample ("" where a sample has no value).
        """
        varied = sorted({k for s in self.samples for k in s.values})
        header = ["index", "status", "message", *varied,
                  *[f"{c}:{m}" for c in self.controllers for m in self.metrics]]
        rows: list[list[Any]] = [header]
        for s in self.samples:
            figures = [s.metrics.get(c, {}).get(m, "") for c in self.controllers for m in self.metrics]
            rows.append([s.index, s.status, s.message, *[s.values.get(k, "") for k in varied], *figures])
        return rows
