"""A student's lab set of a two-cart rig, simulated apart from the toolkit's model (for tests and
benchmarks: logs the package's own step did not make).

The rig: the IP02 cart (mass Mc) driven by a force, a spring Ks to the load cart (Mc2), viscous
damping Beq1, Beq2 and Coulomb friction Fcoul1, Fcoul2 that sticks (a cart at rest holds while
the force on it stays within its Coulomb level; the breakaway force is the Coulomb level), the
spring force ``Ks (xc - x2 - x2_offset)``. The force is in volt units (the lab's convention: the
command in V reads as the cart force): the amplifier clips the command at ±`saturation` V before
it acts, and a small force noise (V) is added per sample. Lengths in m, masses in V·s²/m,
dampings in V·s/m, Ks in V/m.

The integrator is exact between mode changes: with each cart sliding (friction of a fixed sign)
or stuck, the equations are linear with a constant input over a sample, so the state moves by
the matrix exponential of that mode. A sample is taken in `SUBSTEPS` pieces; a piece whose end
shows a mode change (a sliding cart's velocity changed sign, a stuck cart's force passed its
Coulomb level) is cut at the instant of the change, found by root finding on the exact
solution, and continued in the new mode from there. The sensors: encoder positions quantised to
`ENCODER` m after a small Gaussian noise, velocities as backward differences of them.

The lab set (:func:`lab_set`): P-control position runs on the load cart (a stable gain and one
near the sampled loop's limit) and on the IP02 cart (collocated), each with reference steps, and
open-loop square waves at two amplitudes logged as velocities only; :func:`held_out_run` is a
fresh closed-loop run of the same rig. :func:`draw_rigs` draws rigs around the lab group's model.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from lfjc_opt.io.log import Log

#: The IP02 encoders' resolution (m/count): 4096 counts/rev on a 14.8 mm pinion.
ENCODER = 22.7485e-6
#: Pieces of a sample between the checks for a mode change.
SUBSTEPS = 2
#: The lab group's model (preset "lab"), the centre of the drawn rigs.
LAB = {"Mc": 0.31231, "Mc2": 0.16865, "Ks": 25.0, "Beq1": 25.7, "Beq2": 2.6, "Fcoul1": 0.5431, "Fcoul2": 0.0543}
#: The parameters a fit estimates, with their true values in a Rig.
PARAMETERS = tuple(LAB) + ("x2_offset",)


@dataclass(frozen=True)
class Rig:
    """One rig: the seven model parameters (volt units, see the module's docstring), the spring
    zero `x2_offset` (m), the amplifier's `saturation` (V), the position noise before
    quantisation `noise` (m), the force noise `force_noise` (V, per sample) and the encoders'
    resolution `encoder` (m/count; 0 reads the positions unquantised, for controlled
    experiments)."""

    Mc: float
    Mc2: float
    Ks: float
    Beq1: float
    Beq2: float
    Fcoul1: float
    Fcoul2: float
    x2_offset: float = 0.0
    saturation: float = 10.0
    noise: float = 2e-6
    force_noise: float = 0.005
    encoder: float = ENCODER
    name: str = ""

    def truth(self) -> dict[str, float]:
        """The true value of every fitted parameter (:data:`PARAMETERS`)."""
        return {name: float(getattr(self, name)) for name in PARAMETERS}


class _Modes:
    """Each mode's exact one-piece map, cached: (stuck1, stuck2, h) -> (Φ, Γ) with
    ``x(h) = Φ x(0) + Γ c`` for ``x' = A x + c``."""

    def __init__(self, rig: Rig):
        self.rig = rig
        self.cache: dict[tuple[bool, bool, float], tuple[np.ndarray, np.ndarray]] = {}

    def matrix(self, stuck: tuple[bool, bool]) -> np.ndarray:
        r = self.rig
        A = np.zeros((4, 4))
        if not stuck[0]:
            A[0, 2] = 1.0
            A[2] = [-r.Ks / r.Mc, r.Ks / r.Mc, -r.Beq1 / r.Mc, 0.0]
        if not stuck[1]:
            A[1, 3] = 1.0
            A[3] = [r.Ks / r.Mc2, -r.Ks / r.Mc2, 0.0, -r.Beq2 / r.Mc2]
        return A

    def maps(self, stuck: tuple[bool, bool], h: float, cache: bool = True) -> tuple[np.ndarray, np.ndarray]:
        key = (stuck[0], stuck[1], h)
        if key in self.cache:
            return self.cache[key]
        block = np.zeros((8, 8))
        block[:4, :4] = self.matrix(stuck)
        block[:4, 4:] = np.eye(4)
        E = expm(block * h)
        found = (E[:4, :4], E[:4, 4:])
        if cache:
            self.cache[key] = found
        return found


def _forces(x: np.ndarray, f: float, rig: Rig) -> tuple[float, float]:
    """The force on each cart but its friction and damping (V): the applied force and the spring."""
    spring = rig.Ks * (x[0] - x[1] - rig.x2_offset)
    return f - spring, spring


def _constant(f: float, rig: Rig, stuck: list[bool], signs: list[float]) -> np.ndarray:
    """The constant term c of ``x' = A x + c``: the input and the sliding carts' Coulomb forces."""
    c = np.zeros(4)
    if not stuck[0]:
        c[2] = (f - signs[0] * rig.Fcoul1 + rig.Ks * rig.x2_offset) / rig.Mc
    if not stuck[1]:
        c[3] = (-signs[1] * rig.Fcoul2 - rig.Ks * rig.x2_offset) / rig.Mc2
    return c


def _settle(x: np.ndarray, f: float, rig: Rig, stuck: list[bool], signs: list[float]) -> None:
    """Carts at rest pushed past their Coulomb level slide, in the push's direction."""
    forces = _forces(x, f, rig)
    for i, level in enumerate((rig.Fcoul1, rig.Fcoul2)):
        if stuck[i] and abs(forces[i]) > level:
            stuck[i], signs[i] = False, math.copysign(1.0, forces[i])


def _change(x: np.ndarray, f: float, rig: Rig, stuck: list[bool], signs: list[float]) -> list[float]:
    """Per cart, a value whose sign turning positive marks a mode change at state `x`."""
    forces = _forces(x, f, rig)
    levels = (rig.Fcoul1, rig.Fcoul2)
    return [abs(forces[i]) - levels[i] if stuck[i] else -signs[i] * x[2 + i] for i in range(2)]


def _crossing(g, left: float) -> float:
    """The first time in [0, `left`] where `g` (negative before, positive at `left`) turns
    positive. A cart that has just started to slide starts at ``g = 0`` (at rest) and is
    negative just after: the search then starts at the first such instant found."""
    start = 0.0
    if g(0.0) >= 0.0:
        start = next((left * 0.5 ** j for j in range(1, 60) if g(left * 0.5 ** j) < 0.0), 0.0)
        if start == 0.0:
            return 0.0
    return brentq(g, start, left, xtol=1e-12)


def step(x: np.ndarray, f: float, rig: Rig, stuck: list[bool], signs: list[float], Ts: float,
         modes: _Modes) -> np.ndarray:
    """The state (4,) ``[xc, x2, dxc, dx2]`` one sample of `Ts` s later under the applied force
    `f` (V); `stuck` and `signs` (each cart's mode and sliding direction) are updated in place."""
    h = Ts / SUBSTEPS
    for _ in range(SUBSTEPS):
        left = h
        for _ in range(100):
            _settle(x, f, rig, stuck, signs)
            key = (stuck[0], stuck[1])
            c = _constant(f, rig, stuck, signs)
            Phi, Gamma = modes.maps(key, h if left == h else left, cache=left == h)
            end = Phi @ x + Gamma @ c
            change = _change(end, f, rig, stuck, signs)
            if max(change) <= 0.0:
                x = end
                break

            def at(tau: float, x=x, key=key, c=c) -> np.ndarray:
                P, G = modes.maps(key, tau, cache=False)
                return P @ x + G @ c

            def g(tau: float, i: int) -> float:
                return _change(at(tau), f, rig, stuck, signs)[i]

            tau, i = min((_crossing(lambda tau, i=i: g(tau, i), left), i) for i in range(2) if change[i] > 0.0)
            x = at(tau) if tau > 0.0 else x.copy()
            if stuck[i]:  # pushed past its Coulomb level: it slides
                stuck[i], signs[i] = False, math.copysign(1.0, _forces(x, f, rig)[i])
            else:  # came to rest: it sticks (and slides back at once when pushed past its level)
                x[2 + i], stuck[i] = 0.0, True
            left -= tau
            if left <= 1e-12:
                break
        else:
            raise RuntimeError(f"rig {rig.name!r}: more than 100 mode changes in {h} s")
    return x


def run(rig: Rig, Ts: float, n: int, command, seed: int, x0: np.ndarray | None = None
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate `n` samples from `x0` (4,), carts at rest (0 when None); `command(k, y)` gives
    the command (V) at sample k from the measured positions y (2,): the encoders' reading of the
    state after a Gaussian noise of ``rig.noise`` (m). The amplifier clips the command at
    ``rig.saturation`` and adds ``rig.force_noise``. Returns the commands (n,), the measured
    positions (n, 2) and the true states (n, 4)."""
    rng = np.random.default_rng(seed)
    noise = rig.noise * rng.standard_normal((n, 2))
    force_noise = rig.force_noise * rng.standard_normal(n)
    modes = _Modes(rig)
    x = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float).copy()
    stuck, signs = [True, True], [1.0, 1.0]
    u, y, states = np.empty(n), np.empty((n, 2)), np.empty((n, 4))
    for k in range(n):
        states[k] = x
        y[k] = x[:2] + noise[k]
        if rig.encoder > 0.0:
            y[k] = np.round(y[k] / rig.encoder) * rig.encoder
        u[k] = command(k, y[k])
        f = min(max(u[k], -rig.saturation), rig.saturation) + force_noise[k]
        x = step(x, f, rig, stuck, signs, Ts, modes)
    return u, y, states


def critical_gain(rig: Rig, Ts: float, cart: int = 2) -> float:
    """The largest P gain (V/m) on the position of `cart` (1 or 2) for which the sampled linear
    loop ``u[k] = -K x_cart[k]`` (zero-order hold, no friction) is stable; inf when every gain is."""
    A = _Modes(rig).matrix((False, False))
    block = np.zeros((5, 5))
    block[:4, :4], block[2, 4] = A, 1.0 / rig.Mc
    E = expm(block * Ts)
    Phi, Gamma = E[:4, :4], E[:4, 4]
    C = np.eye(4)[cart - 1]

    def radius(K: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(Phi - K * np.outer(Gamma, C)))))

    low, high = 0.0, 1.0
    while radius(high) < 1.0:
        high *= 2.0
        if high > 1e7:
            return math.inf
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if radius(mid) < 1.0 else (low, mid)
    return low


def _rest(rig: Rig, rng: np.random.Generator) -> np.ndarray:
    """A state at rest the carts can hold: the IP02 cart at 0, the load cart within its stick band."""
    band = 0.8 * rig.Fcoul2 / rig.Ks
    return np.array([0.0, -rig.x2_offset + rng.uniform(-band, band), 0.0, 0.0])


def _steps(levels: list[float], n: int, Ts: float, first: float = 0.25) -> np.ndarray:
    """A reference (n,) that starts at 0 and moves to each of `levels` in turn, `first` s then every second."""
    t = np.arange(n) * Ts
    r = np.zeros(n)
    for j, level in enumerate(levels):
        r[t >= first + j] = level
    return r


def position_run(rig: Rig, cart: int, gain: float, levels: list[float], duration: float, Ts: float, seed: int,
                 name: str) -> Log:
    """A P-control run on `cart` (1 or 2): ``u = gain (r - x_cart)`` (V) with the measured
    position, the reference stepping through `levels` (m); the log holds the controller's
    command (before the amplifier clips it) and both encoders."""
    n = int(round(duration / Ts)) + 1
    r = _steps(levels, n, Ts)
    rng = np.random.default_rng(seed)
    u, y, _ = run(rig, Ts, n, lambda k, y: gain * (r[k] - y[cart - 1]), seed + 1, _rest(rig, rng))
    return Log(np.arange(n) * Ts, u, xc=y[:, 0], x2=y[:, 1], name=name,
               description=f"P control of cart {cart}, gain {gain:.4g} V/m")


def square_run(rig: Rig, amplitude: float, duration: float, Ts: float, seed: int, name: str,
               period: float = 2.0) -> Log:
    """An open-loop square wave of ±`amplitude` V (`period` s), logged as velocities only
    (backward differences of the encoders)."""
    n = int(round(duration / Ts)) + 1
    t = np.arange(n) * Ts
    square = np.where((t % period) < period / 2, amplitude, -amplitude)
    rng = np.random.default_rng(seed)
    u, y, _ = run(rig, Ts, n, lambda k, y: square[k], seed + 1, _rest(rig, rng))
    dy = np.vstack([np.zeros((1, 2)), np.diff(y, axis=0) / Ts])
    return Log(t, u, dxc=dy[:, 0], dx2=dy[:, 1], name=name, description=f"open-loop square ±{amplitude:.3g} V")


def _step_size(rig: Rig, gain: float) -> float:
    """A reference step (m) whose largest jump (twice it) asks for 1.2 times the saturation at `gain`."""
    return float(np.clip(0.6 * rig.saturation / gain, 5e-3, 30e-3))


def _square_amplitude(rig: Rig, speed: float) -> float:
    """The command (V) that drives both carts at `speed` (m/s) against their friction, within the saturation."""
    return min(rig.Fcoul1 + rig.Fcoul2 + (rig.Beq1 + rig.Beq2) * speed, 0.9 * rig.saturation)


def lab_set(rig: Rig, seed: int, duration: float = 4.0, square_duration: float = 8.0, Ts: float = 1e-3,
            speeds: tuple[float, ...] = (0.04, 0.08)) -> list[Log]:
    """A student's lab set: P control of the load cart at 0.35 and 0.7 of the sampled loop's
    critical gain, of the IP02 cart at the latter gain (`duration` s each, reference steps of
    a, -a, a/2, 0), and square waves (`square_duration` s, velocities only) at the amplitudes
    that drive the carts at each of `speeds` (m/s). The steps follow the saturation (the largest
    jump asks for 1.2 times it at the higher gain), not the friction: on a rig whose IP02 cart
    has a strong Coulomb level the stable loop may not move the carts at all, as a student's
    first try may not."""
    limit = critical_gain(rig, Ts)
    a = _step_size(rig, 0.7 * limit)
    levels = [a, -a, 0.5 * a, 0.0]
    logs = [position_run(rig, 2, 0.35 * limit, levels, duration, Ts, seed, "cart2-stable"),
            position_run(rig, 2, 0.7 * limit, levels, duration, Ts, seed + 10, "cart2-limit"),
            position_run(rig, 1, 0.7 * limit, levels, duration, Ts, seed + 20, "cart1")]
    logs += [square_run(rig, _square_amplitude(rig, v), square_duration, Ts, seed + 30 + j, f"square-{j + 1}")
             for j, v in enumerate(speeds)]
    return logs


def held_out_run(rig: Rig, seed: int, duration: float = 4.0, Ts: float = 1e-3) -> Log:
    """A fresh closed-loop run of the rig: P control of the load cart at half the critical gain,
    the reference stepping through -0.8 a, 0.6 a, -0.3 a, 0 (a new seed's noise), its first step
    asking for 2.5 times the carts' Coulomb levels at least (so that the carts move: a score on
    a run where they stay stuck says nothing)."""
    gain = 0.5 * critical_gain(rig, Ts)
    moving = 2.5 * (rig.Fcoul1 + rig.Fcoul2) / (0.8 * gain)
    a = float(np.clip(max(_step_size(rig, 0.7 / 0.5 * gain), moving), 5e-3, 50e-3))
    return position_run(rig, 2, gain, [-0.8 * a, 0.6 * a, -0.3 * a, 0.0], duration, Ts, seed, "held-out")


def draw_rigs(n: int, seed: int, spread: float = 3.0) -> list[Rig]:
    """`n` rigs around :data:`LAB`: each parameter times a log-uniform factor in
    [1/`spread`, `spread`], the spring zero uniform in ±2 mm, the saturation uniform in 4-10 V.
    The first three are the hard corners: the softest spring (Ks / `spread`), a nearly
    frictionless load cart (Fcoul2 / 100) and the lowest saturation (4 V)."""
    rng = np.random.default_rng(seed)
    rigs = []
    for j in range(n):
        values = {k: v * math.exp(rng.uniform(-math.log(spread), math.log(spread))) for k, v in LAB.items()}
        rigs.append(Rig(**values, x2_offset=rng.uniform(-2e-3, 2e-3), saturation=rng.uniform(4.0, 10.0),
                        name=f"rig-{j:02d}"))
    corners = [("soft-spring", {"Ks": LAB["Ks"] / spread}), ("frictionless-load", {"Fcoul2": LAB["Fcoul2"] / 100}),
               ("low-saturation", {"saturation": 4.0})]
    for j, (label, change) in enumerate(corners[:n]):
        rigs[j] = dataclasses.replace(rigs[j], **change, name=f"rig-{j:02d} ({label})")
    return rigs
