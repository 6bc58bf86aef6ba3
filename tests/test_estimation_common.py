"""Shared settings of the estimation tests (no tests here): the rigs and logs the tests share.

Every synthetic log has position noise 2e-5 m and 22.75 µm encoder quantisation at 1 kHz.
Driven runs use a ±3 V chirp from 1 to 10 Hz: it excites the spring mode and keeps the carts
within a few centimetres (a ±3 V PRBS walks the integrating plant off the track).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

from lfjc_opt.io.log import Log
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.experiments import synthesize

HANDOUT = Parameters.handout()
#: A rig away from the handout's values: the fits start at the handout's and must find these.
TRUE = dataclasses.replace(HANDOUT, Ks=130.0, Beq1=4.2, Beq2=1.6)
CHIRP = {"f0": 1.0, "f1": 10.0}


@lru_cache(maxsize=None)
def driven(seed: int = 0, duration: float = 10.0, rig: Parameters = TRUE) -> Log:
    """A ±3 V chirp run on `rig`, noisy and quantised."""
    return synthesize("chirp", rig, duration=duration, amplitude=3.0, seed=seed, signal_options=CHIRP)


@lru_cache(maxsize=None)
def released(seed: int = 0, clamp_cart: bool = True, rig: Parameters = HANDOUT) -> Log:
    """A 5 s free oscillation from 10 mm, noisy and quantised."""
    return synthesize("free-oscillation", rig, duration=5.0, seed=seed, clamp_cart=clamp_cart)
