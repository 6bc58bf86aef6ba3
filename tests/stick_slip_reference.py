"""An event-based simulator of the two-cart rig with stick-slip friction and one-sided stops,
written apart from the toolkit's model (for tests: synthetic logs the model did not make).

Each cart is in one of three modes: sliding (Coulomb + Stribeck friction of a fixed sign,
viscous damping), stuck (at rest while the force on it stays within its breakaway force) or
held against a stop (at rest while the force pushes it into the stop, or pulls it back by less
than its breakaway force). Between mode changes the equations are smooth and are integrated by
scipy's RK45 at tight tolerances; the mode changes are located as events: a sliding cart's
velocity reaching zero (it sticks or reverses), a stuck cart's force reaching its breakaway
force (it slides), a cart reaching a stop (an inelastic impact), a held cart pulled off it. The input is a force (the
lab's convention), held over each sample. Parameters are a plain dict (SI lengths, forces in
the input's units): Mc, Mc2, Ks, Beq1, Beq2, Fcoul1, Fcoul2, dF1, dF2 (breakaway above
Coulomb), vs1, vs2 (Stribeck velocity), x2_offset (spring zero), and optional stops of the
IP02 cart, xc_max and xc_min.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

SLIDE, STUCK, STOPPED = 0, 1, 2


def _forces(x, u, rig):
    spring = rig["Ks"] * (x[0] - x[1] - rig.get("x2_offset", 0.0))
    return np.array([u - spring, spring])


def _level(v, i, rig):
    return rig[f"Fcoul{i + 1}"] + rig.get(f"dF{i + 1}", 0.0) * math.exp(-(v / rig.get(f"vs{i + 1}", 0.01)) ** 2)


def _breakaway(i, rig):
    return rig[f"Fcoul{i + 1}"] + rig.get(f"dF{i + 1}", 0.0)


def _rhs(x, u, rig, modes, signs):
    F = _forces(x, u, rig)
    acc = np.zeros(2)
    for i in range(2):
        if modes[i] == SLIDE:
            M, B = rig["Mc" if i == 0 else "Mc2"], rig[f"Beq{i + 1}"]
            acc[i] = (F[i] - B * x[2 + i] - signs[i] * _level(x[2 + i], i, rig)) / M
    return np.array([x[2] if modes[0] == SLIDE else 0.0, x[3] if modes[1] == SLIDE else 0.0, acc[0], acc[1]])


def _settle(x, u, rig, modes, signs):
    """The modes of carts at rest under the force that now acts (a new sample's input, or the
    instant a sliding cart came to rest): a stuck cart pushed past its breakaway force slides,
    a cart held against a stop and pulled off it past its breakaway force slides back."""
    F = _forces(x, u, rig)
    for i in range(2):
        Fs = _breakaway(i, rig)
        if modes[i] == STUCK and abs(F[i]) > Fs:
            modes[i], signs[i] = SLIDE, 1.0 if F[i] > 0 else -1.0
        elif modes[i] == STOPPED and signs[i] * F[i] < -Fs:  # signs[i]: the side of its stop
            modes[i], signs[i] = SLIDE, -signs[i]
    return modes, signs


def _events(u, rig, modes, signs):
    """Terminal event functions of the current modes, with what each one means."""
    found = []
    for i in range(2):
        if modes[i] == SLIDE:
            found.append((lambda t, x, i=i: x[2 + i], ("rest", i)))
            for name, side in (("xc_max", 1.0), ("xc_min", -1.0)):
                if i == 0 and name in rig and side == signs[0]:
                    found.append((lambda t, x, s=rig[name], side=side: side * (x[0] - s), ("stop", i)))
        else:
            Fs = _breakaway(i, rig)
            if modes[i] == STUCK:
                found.append((lambda t, x, i=i, Fs=Fs: abs(_forces(x, u, rig)[i]) - Fs, ("slip", i)))
            else:
                found.append((lambda t, x, i=i, Fs=Fs, side=signs[i]: -side * _forces(x, u, rig)[i] - Fs,
                              ("leave", i)))
    functions = []
    for f, meaning in found:
        f.terminal = True
        f.direction = 1.0 if meaning[0] in ("slip", "leave", "stop") else -signs[meaning[1]]
        functions.append((f, meaning))
    return functions


def simulate(rig: dict, Ts: float, u: np.ndarray, x0=None) -> np.ndarray:
    """True states (N, 4) at the sample times under the force `u` (N,) held per sample."""
    x = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float).copy()
    modes = [SLIDE if x[2] else STUCK, SLIDE if x[3] else STUCK]
    signs = [float(np.sign(x[2])), float(np.sign(x[3]))]
    out = np.empty((u.size, 4))
    for k in range(u.size):
        out[k] = x
        t, t_end = 0.0, Ts
        modes, signs = _settle(x, u[k], rig, modes, signs)
        for _ in range(1000):
            events = _events(u[k], rig, modes, signs)
            sol = solve_ivp(lambda s, y: _rhs(y, u[k], rig, modes, signs), (t, t_end), x, method="RK45",
                            rtol=1e-10, atol=1e-13, events=[f for f, _ in events])
            x = sol.y[:, -1].copy()
            hit = [j for j, times in enumerate(sol.t_events) if times.size]
            if sol.status != 1 or not hit:
                break
            j = min(hit, key=lambda j: sol.t_events[j][0])
            t = float(sol.t_events[j][0])
            x = sol.y_events[j][0].copy()
            kind, i = events[j][1]
            if kind == "rest":  # it sticks, or reverses when pushed past breakaway
                x[2 + i], modes[i] = 0.0, STUCK
                modes, signs = _settle(x, u[k], rig, modes, signs)
            elif kind == "stop":  # an inelastic impact; signs[i] keeps the stop's side
                x[i], x[2 + i], modes[i] = rig["xc_max"] if signs[i] > 0 else rig["xc_min"], 0.0, STOPPED
            elif kind == "slip":
                F = _forces(x, u[k], rig)
                modes[i], signs[i] = SLIDE, 1.0 if F[i] > 0 else -1.0
            else:  # pulled off the stop
                modes[i], signs[i] = SLIDE, -signs[i]
            if t_end - t < 1e-12:
                break
    return out


def measure(states: np.ndarray, noise: float, resolution: float, seed: int) -> np.ndarray:
    """Encoder positions (N, 2): Gaussian noise of `noise` (m), then rounded to `resolution` (m)."""
    rng = np.random.default_rng(seed)
    y = states[:, :2] + noise * rng.standard_normal((states.shape[0], 2))
    return np.round(y / resolution) * resolution
