"""The Assignment 2 model report: masses, A and B, poles, stability, type, observability."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.analysis.properties import observability_rank, poles, stability, system_type
from lfjc_opt.model.eom import INPUT_NAMES, INPUT_UNITS, unit_for_input
from lfjc_opt.model.linear import state_space
from lfjc_opt.rig.parameters import Parameters

__all__ = ["model_report"]

#: The handout's two output matrices: cart position, and cart velocity.
HANDOUT_OUTPUTS = {"C1": [[1.0, 0.0, 0.0, 0.0]], "C2": [[0.0, 0.0, 1.0, 0.0]]}


def model_report(params: Parameters | None = None, input: str = "voltage") -> dict[str, Any]:
    """The report on the rig `params` with the `input` kind, as a JSON-ready dict.

    Parameters
    ----------
    params : Parameters or None
        The rig; the handout's when None.
    input : str
        ``"voltage"`` or ``"force"``.

    Returns
    -------
    dict
        ``input``, Mc, Mc2 (kg, or V·s²/m for a force input), A, B, poles as ``[re, im]`` (1/s),
        ``stable``, ``verdict``, ``reason``, ``type`` and ``observability_rank``.
    """
    params = Parameters.handout() if params is None else params
    model = state_space(params, input=input)
    lam = poles(model)
    verdict = stability(model)
    return {
        "input": input,
        "Mc": params.Mc,
        "Mc2": params.Mc2,
        "A": model.A.tolist(),
        "B": model.B.tolist(),
        "poles": [[float(z.real), float(z.imag)] for z in lam],
        "stable": verdict.stable,
        "verdict": verdict.verdict,
        "reason": verdict.reason,
        "type": system_type(model),
        "observability_rank": {name: observability_rank(model, C) for name, C in HANDOUT_OUTPUTS.items()},
    }


def _matrix(rows: list[list[float]]) -> str:
    return "\n".join("    [" + "  ".join(f"{v:9.3f}" for v in row) + " ]" for row in rows)


def format_model_report(report: dict[str, Any]) -> str:
    """The report as text, matrices to 3 decimals as in the handout."""
    pole_text = ", ".join(f"{re:.3f} {'+' if im >= 0 else '-'} {abs(im):.3f}j" if im else f"{re:.3f}"
                          for re, im in report["poles"])
    type_word = {0: "zero", 1: "one", 2: "two"}.get(report["type"], str(report["type"]))
    ranks = report["observability_rank"]
    kind = report.get("input", "voltage")
    mass, hint = unit_for_input("kg", kind), ", Hint 2" if kind == "voltage" else ""
    lines = [
        f"Mc  = {report['Mc']:.4f} {mass}   (IP02 cart{hint})",
        f"Mc2 = {report['Mc2']:.4f} {mass}   (load cart{hint})",
        f"A (state [xc, x2, dxc, dx2] in m, m, m/s, m/s; input: {INPUT_NAMES[kind]} in {INPUT_UNITS[kind]}) =",
        _matrix(report["A"]),
        f"B (m/s² per {INPUT_UNITS[kind]}, in the acceleration rows) =", _matrix(report["B"]),
        f"open-loop poles (1/s): {pole_text}",
        f"stability: {report['verdict']} ({report['reason']})",
        f"system type: {type_word} ({report['type']} pole(s) at the origin)",
        "observability: " + ", ".join(
            f"{name} = {np.array(HANDOUT_OUTPUTS[name]).astype(int).tolist()[0]}: rank {r}"
            f" ({'fully observable' if r == 4 else 'not fully observable'})" for name, r in ranks.items()),
    ]
    return "\n".join(lines)
