"""The toolkit's one Bode gain convention: a gain in m/V (or (m/s)/V) per unit of the input, in
dB re 1 m/V on request; used by the frequency responses, the command line's text and the figures."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.errors import OutputNameError
from lfjc_opt.model.eom import INPUT_UNITS, STATE_NAMES, STATE_UNITS, check_input_kind

#: What a gain in dB is relative to: 1 m (or 1 m/s) per unit of the input, the gain's own SI unit.
DB_REFERENCE = "re 1 {unit}"


def gain_db(gain: Any) -> np.ndarray:
    """`gain` (m/V or (m/s)/V) in dB re 1 m/V (or (m/s)/V), ``20 log10 |G|``; a zero gain gives
    a large negative value, not -inf."""
    return 20.0 * np.log10(np.maximum(np.abs(np.asarray(gain, dtype=float)), 1e-300))


def gain_unit(output: str, input: str = "voltage", db: bool = False) -> str:
    """The unit of the gain from `input` (``"voltage"`` or ``"force"``) to `output` (``xc, x2,
    dxc, dx2``): ``"m/V"`` or ``"(m/s)/V"``, or with `db` ``"dB re 1 m/V"``.

    Raises
    ------
    OutputNameError, InputKindError
        An unknown output or input kind.
    """
    if output not in STATE_NAMES:
        raise OutputNameError(f"unknown output {output!r}; valid outputs: {', '.join(STATE_NAMES)}")
    out = STATE_UNITS[STATE_NAMES.index(output)]
    unit = f"{f'({out})' if '/' in out else out}/{INPUT_UNITS[check_input_kind(input)]}"
    return f"dB {DB_REFERENCE.format(unit=unit)}" if db else unit
