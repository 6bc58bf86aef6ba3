"""Shared logs of the frequency-response tests (no tests here): sine runs of a known rig.

Each run is read by the rig's encoders as :class:`lfjc_opt.simulation.plant.Sensor` models them
(2e-5 m noise, 22.75 µm quantisation) at 1 kHz, 8 s long like the lab's sweep runs, ±2 V.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from lfjc_opt import Log, Parameters, Sensor
from lfjc_opt.simulation.plant import simulate_states

HANDOUT = Parameters.handout()
#: The rig the sweeps are recorded on; fits start at the handout's values and must find it.
TRUE = dataclasses.replace(HANDOUT, Ks=185.0, Beq1=6.2, Beq2=0.9)
#: The lab's sweep frequencies (Hz), as in the real 2-6 runs.
SWEEP = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 8.0, 12.0, 16.0, 20.0)


@lru_cache(maxsize=None)
def sine_run(frequency: float, seed: int = 0, duration: float = 8.0, amplitude: float = 2.0,
             rig: Parameters = TRUE, velocities: bool = False) -> Log:
    """A sine run at `frequency` Hz on `rig`: encoder positions, and (with `velocities`) the
    true velocities with 1 mm/s noise."""
    t = np.arange(int(round(duration * 1000)) + 1) / 1000.0
    u = amplitude * np.sin(2 * np.pi * frequency * t)
    x = simulate_states(rig, t, u)
    rng = np.random.default_rng(seed)
    y = Sensor().measure(x[:, :2], rig, rng)
    extra = {"dxc": x[:, 2] + 1e-3 * rng.standard_normal(t.size), "dx2": x[:, 3] + 1e-3 * rng.standard_normal(t.size)} \
        if velocities else {}
    return Log(t=t, vm=u, xc=y[:, 0], x2=y[:, 1], name=f"sine {frequency:g} Hz", **extra)


def sweep(seed: int = 0) -> tuple[Log, ...]:
    """One sine run per frequency of :data:`SWEEP`."""
    return tuple(sine_run(f, seed + k) for k, f in enumerate(SWEEP))
