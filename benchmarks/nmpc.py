"""The nonlinear MPC (RTI) and the MHE in real time, and what they buy on a rig with friction,
side by side with the linear MPC and the Kalman filter in the same run.

Timing (N = M = 50, Ts = 10 ms; the handout's rig with Coulomb friction 0.8 / 1.0 N at
v_coulomb = 1 mm/s; limits du_max = 1 V/sample, soft x_max = 0.3 m and deflection 0.05 m;
no deadline, so that every step solves and is timed whole):

- T1: a 12 s closed loop on the continuous plant with encoder noise and quantisation, the
  load-cart target switching between +50 and -50 mm every second (the carts stick and break
  away at every switch). Contenders, interleaved sample by sample in rotating order, each on
  its own plant with the same noise: linear MPC + Kalman filter, NMPC (one RTI iteration per
  sample) + MHE, the same prepared between samples (``feedback`` at the sample; after it the
  MHE's ``predict``, which runs its next window's forward pass, and the NMPC's ``prepare``,
  timed apart), NMPC (two iterations) + MHE. The latency is the work from the measurement to
  the command: the estimator's correct plus the controller's step (or feedback).
- T2: 150 random states, each from a cold start (``reset`` before the step: the NMPC's
  trajectory is the state held), for the MPC and the NMPC.

For each: median, p99 and max of the process's CPU time (``time.process_time``) and of the wall time (the wall
figures include preemption by other processes on a shared machine; the CPU figures do not),
and the p99 CPU as a multiple of the linear MPC's (or the Kalman filter's) in the same run.

Steady state on the fitted real rig (and on two synthetic sticking rigs: the timing rig, and
the same controllers on a plant with 50 % more friction): the README's recipe (prediction fit, 0.2 s windows,
the stick-slip law, the spring zero free, the input limit at half the largest logged command) on the shared real
runs 2-2, 2-3 and 2-4, whose model is driven by the command as a force in volt units; the
closed loop runs the equivalent voltage-input rig (every force scaled by the motor's force
gain, the back-EMF taken out of the damping: the same dynamics). Without the shared runs a
stand-in with the real fit's friction size is used, and the file says so. A 50 mm step for
4 s, NMPC + MHE against MPC + KF (with and without the disturbance state) and LQR + KF; the
steady-state error is the mean of the last 0.5 s.

C export: the same NMPC and MHE exported (``mpc.export_c(nmpc, mhe)``), built with the
Makefile's flags and run through ctypes beside the Python pair on the same measurements of
a T1-like loop (the plant driven by the Python moves): the C loop's one-call step and its
feedback / prepare apart, per phase, with the Python pair's in the same run, the largest
|u_C - u_Python| (also with the C objects linked to the DAQP binary the Python package runs:
Python and C run the same generated code, so what remains is DAQP's own build), and the code + data (``size``) and RAM (sizeof, and what its init allocates: DAQP's workspace) of the export. Skipped
with the reason where there is no C compiler or DAQP's sources cannot be had.

Run: ``python benchmarks/nmpc.py`` (about 2 min; ``--quick``: one repetition, shorter
runs; ``--only C`` etc.: some sections, printed only). Writes ``benchmarks/results/nmpc.txt``
and ``.json`` (atomically).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from lfjc_opt import Parameters
from lfjc_opt.io.files import atomic_write_text
from lfjc_opt.rig.presets import preset
from lfjc_opt.rig.rig_model import RigModel
from lfjc_opt.simulation.plant import Plant, Sensor
from mpc import MHE, MPC, NMPC, KalmanFilter
from mpc.closedloop.comparison import compare_on_friction

Ts, N, M, REPEATS = 0.01, 50, 50, 3
RIG = dataclasses.replace(Parameters.handout(), Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)
LIMITS = {"du_max": 1.0, "x_max": 0.3, "deflection_max": 0.05}
RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real" / "mte360-two-cart"
REAL_RUNS = ("2-1/2_1.mat", "2-2/2_2_0-265.mat", "2-3/2_3_0-270.mat", "2-4/2_4_0-270.mat")
#: Targets of the design (s): NMPC step p99 CPU and max wall, MHE step p99 CPU; prepared
#: between samples: the feedback's p99 CPU and the latency's (MHE correct + NMPC feedback).
TARGETS = {"nmpc_p99_cpu": 1e-3, "nmpc_max_wall": 0.5 * Ts, "mhe_p99_cpu": 2e-3, "ratio": 5.0,
           "feedback_p99_cpu": 150e-6, "latency_p99_cpu": 500e-6}
PREPARED = "NMPC + MHE, prepared"


class Clock:
    """Wall and thread-CPU time of each call of a function."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def __call__(self, fn, *args):
        w, c = time.perf_counter(), time.process_time()
        out = fn(*args)
        self.cpu.append(time.process_time() - c)
        self.wall.append(time.perf_counter() - w)
        return out

    def figures(self, skip: int = 0, plus: "Clock | None" = None) -> dict[str, float]:
        """Median, p99 and max of the CPU and wall times after `skip` calls; with `plus`, of
        the sums call by call with that clock's."""
        w, c = np.array(self.wall[skip:]), np.array(self.cpu[skip:])
        if plus is not None:
            w, c = w + np.array(plus.wall[skip:]), c + np.array(plus.cpu[skip:])
        return {"median_cpu": float(np.median(c)), "p99_cpu": float(np.percentile(c, 99)), "max_cpu": float(c.max()),
                "median_wall": float(np.median(w)), "p99_wall": float(np.percentile(w, 99)), "max_wall": float(w.max())}


def contenders() -> dict[str, tuple]:
    """Label -> (controller, estimator)."""
    return {"MPC + KF": (MPC(RIG, Ts, N, deadline=math.inf, **LIMITS), KalmanFilter(RIG, Ts)),
            "NMPC + MHE": (NMPC(RIG, Ts, N, deadline=math.inf, **LIMITS), MHE(RIG, Ts, M)),
            PREPARED: (NMPC(RIG, Ts, N, deadline=math.inf, **LIMITS), MHE(RIG, Ts, M)),
            "NMPC (K = 2) + MHE": (NMPC(RIG, Ts, N, iterations=2, deadline=math.inf, **LIMITS), MHE(RIG, Ts, M))}


def switching_loop(n: int) -> dict[str, dict]:
    """T1: every contender's closed loop, interleaved; the step and estimator times."""
    pairs = contenders()
    sensor = Sensor()
    quantise = sensor.quantiser(RIG)
    noise = sensor.noise((n, 2), np.random.default_rng(0))
    state = {name: {"x": np.zeros(4), "plant": Plant(RIG, Ts), "step": Clock(), "est": Clock(), "prep": [],
                    "predict": Clock(), "prepare": Clock()} for name in pairs}
    for controller, _ in pairs.values():
        controller.reset()
    names = list(pairs)
    for k in range(n):
        r = 0.05 if (k // 100) % 2 == 0 else -0.05
        for name in names[k % len(names):] + names[:k % len(names)]:
            controller, estimator = pairs[name]
            s = state[name]
            y = quantise(s["x"][:2] + noise[k])
            if k == 0:
                estimator.reset(np.array([y[0], y[1], 0.0, 0.0]))
            x_hat, d = s["est"](estimator.correct, y)
            if name == PREPARED:                           # prepared after the previous sample
                u = float(s["plant"].applied(s["step"](controller.feedback, x_hat, r, d)))
                s["predict"](estimator.predict, u)
                controller.set_parameters(estimator.parameters)
                s["prepare"](controller.prepare)
            else:
                if hasattr(controller, "set_parameters"):
                    controller.set_parameters(estimator.parameters)
                u = float(s["plant"].applied(s["step"](controller.step, x_hat, r, d)))
                if hasattr(controller, "set_parameters"):
                    s["prep"].append(controller.preparation_time)
                s["predict"](estimator.predict, u)
            s["x"] = s["plant"].step(s["x"], u)
    out = {}
    for name, (controller, _) in pairs.items():
        s = state[name]
        stats = controller.stats
        out[name] = {"step": s["step"].figures(), "estimator": s["est"].figures(M + 1),
                     "latency": s["step"].figures(M + 1, plus=s["est"]), "predict": s["predict"].figures(M + 1),
                     "iterations_p99": float(np.percentile(stats.iterations, 99)),
                     "iterations_max": int(stats.iterations.max()), "fallbacks": stats.fallbacks}
        if s["prep"]:
            out[name]["preparation_median_wall"] = float(np.median(s["prep"]))
        if s["prepare"].cpu:
            out[name]["prepare"] = s["prepare"].figures()
    return out


def cold_states(n: int) -> dict[str, dict]:
    """T2: random states, each from a cold start."""
    rng = np.random.default_rng(2)
    xs = rng.uniform(-1, 1, (n, 4)) * np.array([0.2, 0.2, 0.5, 0.5])
    rs = rng.uniform(-0.2, 0.2, n)
    controllers = {"MPC": MPC(RIG, Ts, N, deadline=math.inf, **LIMITS), "NMPC": NMPC(RIG, Ts, N, deadline=math.inf, **LIMITS)}
    clocks = {name: Clock() for name in controllers}
    for x, r in zip(xs, rs):
        for name, controller in controllers.items():
            controller.reset()
            clocks[name](controller.step, x, float(r))
    return {name: {"step": clocks[name].figures(), "fallbacks": c.stats.fallbacks} for name, c in controllers.items()}


def span(values, scale: float = 1e6, fmt: str = "{:.0f}") -> str:
    lo, hi = min(values) * scale, max(values) * scale
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}–{fmt.format(hi)}"


def timing_table(title: str, reps: list[dict], key: str, base: str) -> list[str]:
    lines = [f"\n{title}", f"  {'':34s} {'median CPU':>11s} {'p99 CPU':>11s} {'max CPU':>11s} {'median wall':>12s} "
             f"{'p99 wall':>11s} {'max wall':>11s} {'p99 CPU x ' + base:>16s}"]
    for name in reps[0]:
        if key not in reps[0][name]:
            continue
        rows = [rep[name][key] for rep in reps]
        ratio = [rep[name][key]["p99_cpu"] / rep[base][key]["p99_cpu"] for rep in reps]
        lines.append(f"  {name:34s} " + " ".join(f"{span([r[f] for r in rows]):>11s}" for f in
                                                ("median_cpu", "p99_cpu", "max_cpu"))
                     + f" {span([r['median_wall'] for r in rows]):>12s} {span([r['p99_wall'] for r in rows]):>11s} "
                     f"{span([r['max_wall'] for r in rows]):>11s} {span(ratio, 1, '{:.1f}'):>16s}")
    return lines


def real_rig() -> tuple[RigModel | Parameters, str]:
    """The fitted real rig (its force-input model, limited to the commands it was fitted on) and
    how it was obtained; a stand-in voltage rig where the recordings are absent."""
    if all((REAL / run).exists() for run in REAL_RUNS):
        from estimation import fit, recipe_candidates  # noqa: PLC0415  (the benchmark's one use of the fit)
        from lfjc_opt.io.labset import read_lab_set  # noqa: PLC0415

        lab_set = read_lab_set(ROOT / "docs" / "labsets" / "mte360.toml")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = fit(lab_set.train, preset("lab").params, lab_set.free, input="force",
                         **recipe_candidates()["stick-slip"])
        limit = result.to_model().limit  # no saturation in the model: the largest command it was fitted on
        model = result.to_model("fitted real rig")
        rig = model.with_limit(model.limit)  # the force model itself: every controller takes it
        fitted = rig.params
        note = (f"fitted on the lab set {', '.join(log.name for log in lab_set.train)} (status {result.status}): "
                f"a force input in volt units, stick-slip friction Fcoul1 = {fitted.Fcoul1:.3f} V, "
                f"Fcoul2 = {fitted.Fcoul2:.3f} V, spring zero {1e3 * fitted.x2_offset:.2f} mm, Mc = {fitted.Mc:.3f} "
                f"V·s²/m, Mc2 = {fitted.Mc2:.3f} V·s²/m, Ks = {fitted.Ks:.1f} V/m, commands up to {limit:.2f} V")
        return rig, note
    force = 0.67 * Parameters.handout().force_gain
    rig = dataclasses.replace(Parameters.handout(), Fcoul1=force, Fcoul2=force, v_coulomb=5e-3, v_max=4.0)
    return rig, (f"STAND-IN (the real runs are not at {REAL}): the handout's rig with the real fit's friction size, "
                 f"0.67 V x force_gain = {force:.3f} N on each cart at v_coulomb 5 mm/s, v_max 4 V")


def steady_state_section(duration: float) -> tuple[list[str], dict]:
    """The comparison on the fitted real rig and on two synthetic sticking rigs."""
    real, note = real_rig()
    heavier = dataclasses.replace(RIG, Fcoul1=1.5 * RIG.Fcoul1, Fcoul2=1.5 * RIG.Fcoul2)
    cases = [("fitted real rig", real, None, note),
             ("synthetic rig", RIG, None, "the handout's rig with Coulomb 0.8 / 1.0 N at 1 mm/s"),
             ("synthetic rig, friction 50 % above the model", RIG, heavier,
              "controllers and estimators built on the synthetic rig; the plant's friction 1.2 / 1.5 N")]
    lines, data = [], {}
    for title, model, plant, about in cases:
        runs = compare_on_friction(model, plant, contenders=("NMPC + MHE", "MPC + KF", "MPC + KF(d)", "LQR + KF"),
                                   duration=duration, **LIMITS)
        lines += [f"\nSteady state on the {title}, 50 mm step, {duration:g} s", f"  rig: {about}",
                  f"  {'':14s} {'ss error (mm)':>14s} {'limit cycle (mm)':>17s} {'IAE (mm·s)':>11s} "
                  f"{'overshoot (%)':>14s} {'saturated (s)':>14s}"]
        case = data[title] = {"rig": about, "runs": {}}
        for r in runs:
            f = r.figures
            case["runs"][r.label] = f
            lines.append(f"  {r.label:14s} {1e3 * f['steady_state_error']:14.3f} {1e3 * f['limit_cycle_amplitude']:17.3f} "
                         f"{1e3 * f['iae']:11.2f} {f['overshoot']:14.1f} {f['time_saturated']:14.2f}")
        nl = abs(case["runs"]["NMPC + MHE"]["steady_state_error"])
        for label in ("MPC + KF", "MPC + KF(d)", "LQR + KF"):
            ratio = abs(case["runs"][label]["steady_state_error"]) / max(nl, 1e-12)
            case[f"ratio vs {label}"] = ratio
            lines.append(f"  |steady-state error| {label} / NMPC + MHE: {ratio:.1f}")
    return lines, data


def targets(timing: list[dict], steady: dict) -> list[str]:
    worst = lambda key, name, part="step": max(rep[name][part][key] for rep in timing)  # noqa: E731
    checks = [("NMPC RTI step (K = 1) p99 CPU", worst("p99_cpu", "NMPC + MHE"), TARGETS["nmpc_p99_cpu"], "s"),
              ("NMPC RTI step (K = 1) max wall", worst("max_wall", "NMPC + MHE"), TARGETS["nmpc_max_wall"], "s"),
              ("MHE step (M = 50) p99 CPU", worst("p99_cpu", "NMPC + MHE", "estimator"), TARGETS["mhe_p99_cpu"], "s"),
              ("prepared: NMPC feedback p99 CPU", worst("p99_cpu", PREPARED), TARGETS["feedback_p99_cpu"], "s"),
              ("prepared: MHE correct + NMPC feedback p99 CPU", worst("p99_cpu", PREPARED, "latency"),
               TARGETS["latency_p99_cpu"], "s")]
    lines = ["\nTargets (worst repetition)"]
    for label, value, bound, _ in checks:
        lines.append(f"  {label}: {1e6 * value:.0f} µs (<= {1e6 * bound:.0f}: {'yes' if value <= bound else 'NO'})")
    ratio = steady["fitted real rig"]["ratio vs MPC + KF"]
    lines.append(f"  steady-state error on the fitted real rig, MPC + KF / NMPC + MHE: {ratio:.1f} (>= {TARGETS['ratio']:g}: "
                 f"{'yes' if ratio >= TARGETS['ratio'] else 'NO'})")
    return lines


def c_export_section(n: int) -> list[str]:
    """The C export of the NMPC and MHE beside the Python pair (module docstring)."""
    import subprocess  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    from mpc import ExportError, export_c  # noqa: PLC0415
    from mpc.export.binding import build, compiler, init_heap_bytes, object_sizes  # noqa: PLC0415
    from mpc.export.nonlinear_binding import NonlinearLibrary  # noqa: PLC0415

    title = f"\nC export: NMPC + MHE as C ({n} samples, ±50 mm switches every 1 s; CPU times in µs)"
    if compiler() is None:
        return [title, "  skipped: no C compiler"]
    with tempfile.TemporaryDirectory(prefix="lfjc-nmpc-c-") as tmp:
        nmpc, mhe = NMPC(RIG, Ts, N, deadline=math.inf, **LIMITS), MHE(RIG, Ts, M)
        try:
            export_c(nmpc, Path(tmp) / "c", estimator=mhe, name="lfjc_nmpc")
            so = build(Path(tmp) / "c", "shared")
            build(Path(tmp) / "c", "all")
        except ExportError as exc:
            return [title, f"  skipped: {exc}"]
        sizes, heap = object_sizes(Path(tmp) / "c"), init_heap_bytes(Path(tmp) / "c")
        # the same objects linked to the DAQP binary the Python package runs (its extension module
        # exports DAQP's C API): what remains of the gap is DAQP's own build
        import daqp  # noqa: PLC0415
        linked = Path(tmp) / "c" / "linked.so"
        link = subprocess.run([compiler(), "-shared", "-o", str(linked), *(str(Path(tmp) / "c" / "build" / f) for f in
                               ("lfjc_nmpc.o", "lfjc_nmpc_model.o")), daqp.__file__, "-lm"], capture_output=True)
        clocks = {key: Clock() for key in ("py step", "c step", "py feedback", "c feedback", "py prepare",
                                           "c prepare", "py linked", "c linked")}
        gaps = {"one-call step": [], "prepare / feedback apart": [],
                "one-call step, C linked to the Python package's DAQP binary": []}
        passes = [(False, so, "step"), (True, so, "")] + ([(False, linked, "linked")] if not link.returncode else [])
        for split, library, timed in passes:
            py_c, py_m = NMPC(RIG, Ts, N, deadline=math.inf, **LIMITS), MHE(RIG, Ts, M)
            lib = NonlinearLibrary(library, "lfjc_nmpc", loop=True)
            sensor = Sensor()
            quantise, noise = sensor.quantiser(RIG), sensor.noise((n, 2), np.random.default_rng(0))
            plant, x = Plant(RIG, Ts), np.zeros(4)
            for k in range(n):
                r = 0.05 if (k // 100) % 2 == 0 else -0.05
                y = quantise(x[:2] + noise[k])
                if k == 0:
                    py_m.reset(np.array([y[0], y[1], 0.0, 0.0]))
                if split:
                    def feedback() -> float:
                        x_hat, d = py_m.correct(y)
                        return py_c.feedback(x_hat, r, d)
                    u = clocks["py feedback"](feedback)
                    uc = clocks["c feedback"](lib.loop_feedback, y, r)

                    def prepare() -> None:
                        py_m.predict(u)
                        py_c.set_parameters(py_m.parameters)
                        py_c.prepare()
                    clocks["py prepare"](prepare)
                    clocks["c prepare"](lib.loop_prepare)
                else:
                    def step() -> float:
                        x_hat, d = py_m.correct(y)
                        py_c.set_parameters(py_m.parameters)
                        command = py_c.step(x_hat, r, d)
                        py_m.predict(command)
                        return command
                    u = clocks[f"py {timed}"](step)
                    uc = clocks[f"c {timed}"](lib.loop_step, y, r)
                gaps[list(gaps)[len(passes) - 1 if timed == "linked" else int(split)]].append(abs(uc - u))
                x = plant.step(x, float(plant.applied(u)))
        ram = lib.struct_bytes
    lines = [title, f"  {'':44s} {'median CPU':>11s} {'p99 CPU':>11s} {'max CPU':>11s} {'p99 Python / C':>15s}"]
    for what, label in (("step", "MHE correct + NMPC step + predict"), ("feedback", "MHE correct + NMPC feedback"),
                        ("prepare", "MHE predict + NMPC prepare")):
        for side in ("py", "c"):
            f = clocks[f"{side} {what}"].figures(M + 1)
            ratio = clocks[f"py {what}"].figures(M + 1)["p99_cpu"] / clocks[f"c {what}"].figures(M + 1)["p99_cpu"]
            lines.append(f"  {('Python ' if side == 'py' else 'C ') + label:44s} {1e6 * f['median_cpu']:11.0f} "
                         f"{1e6 * f['p99_cpu']:11.0f} {1e6 * f['max_cpu']:11.0f} {ratio if side == 'c' else 1.0:15.2f}")
    for label, g in gaps.items():
        if not g:
            lines.append(f"  max |u_C - u_Python|, {label}: not run (the daqp extension module does not link here)")
            continue
        g = np.array(g)
        first = int(np.argmax(g > 1e-8)) if np.any(g > 1e-8) else None
        lines.append(f"  max |u_C - u_Python|, {label}: {g.max():.2g} V" + ("" if first is None else
                     f" (above 1e-8 V from sample {first} on; before it {g[:first].max() if first else 0.0:.2g} V)"))
    own = sizes.pop("lfjc_nmpc.o") + sizes.pop("lfjc_nmpc_model.o")
    lines.append(f"  code + data (x86-64, -O2): {(own + sum(sizes.values())) / 1024:.1f} kB (controller, estimator and "
                 f"generated model {own / 1024:.1f} kB, DAQP {sum(sizes.values()) / 1024:.1f} kB); "
                 f"RAM: sizeof(lfjc_nmpc_loop_t) = {ram / 1024:.1f} kB"
                 + ("" if heap is None else f" and DAQP's workspace allocated at init {heap / 1024:.1f} kB: "
                                            f"{(ram + heap) / 1024:.1f} kB in all"))
    return lines


#: The sections ``--only`` runs apart: T1 (the switching loop), T2 (cold states), the steady
#: states, the C export.
SECTIONS = ("T1", "T2", "steady", "C")


def only(sections: list[str], quick: bool) -> None:
    """The sections `sections` alone, printed (as the full run prints them)."""
    repeats, n, cold = (1, 400, 40) if quick else (REPEATS, 1200, 150)
    NMPC(RIG, Ts, N, **LIMITS), MHE(RIG, Ts, M)             # builds (compiled once and cached)
    blocks = []
    if "T1" in sections:
        timing = [switching_loop(n) for _ in range(repeats)]
        blocks += [timing_table(f"T1 controller step ({n} samples, ±50 mm switches every 1 s)", timing, "step", "MPC + KF"),
                   timing_table("T1 latency: estimator correct + controller step (after the first window)", timing,
                                "latency", "MPC + KF"),
                   timing_table("T1 between samples: NMPC prepare", timing, "prepare", PREPARED)]
    if "T2" in sections:
        colds = [cold_states(cold) for _ in range(repeats)]
        blocks.append(timing_table(f"T2 controller step from a cold start ({cold} random states)", colds, "step", "MPC"))
    if "steady" in sections:
        blocks.append(steady_state_section(2.0 if quick else 4.0)[0])
    if "C" in sections:
        blocks.append(c_export_section(n))
    for block in blocks:
        print("\n".join(block), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="one repetition, shorter runs")
    parser.add_argument("--only", action="append", choices=SECTIONS,
                        help="run only this section (repeatable); the results files are then not written")
    args = parser.parse_args()
    if args.only:
        only(args.only, args.quick)
        return
    repeats, n, cold = (1, 400, 40) if args.quick else (REPEATS, 1200, 150)
    t0 = time.perf_counter()
    NMPC(RIG, Ts, N, **LIMITS), MHE(RIG, Ts, M)             # builds (compiled once and cached)
    build = time.perf_counter() - t0
    header = [f"NMPC and MHE, {platform.processor() or platform.machine()} ({os.cpu_count()} cores), python "
              f"{platform.python_version()}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}",
              f"Ts = {Ts} s, N = {N}, M = {M}, rig: handout + Coulomb 0.8 / 1.0 N at 1 mm/s, limits {LIMITS}; "
              f"{repeats} repetition(s), ranges over them; times in µs",
              f"construction of an NMPC and an MHE in this process (C compiled or loaded from the cache): {build:.1f} s"]
    print("\n".join(header), flush=True)
    lines, data = list(header), {"repeats": repeats}
    timing = [switching_loop(n) for _ in range(repeats)]
    data["T1"] = timing
    for block in (timing_table(f"T1 controller step ({n} samples, ±50 mm switches every 1 s)", timing, "step", "MPC + KF"),
                  timing_table("T1 estimator correct (after the first window)", timing, "estimator", "MPC + KF"),
                  timing_table("T1 latency: estimator correct + controller step (after the first window)", timing,
                               "latency", "MPC + KF"),
                  timing_table("T1 between samples: estimator predict (after the first window)", timing, "predict",
                               "MPC + KF"),
                  timing_table("T1 between samples: NMPC prepare", timing, "prepare", PREPARED)):
        print("\n".join(block), flush=True)
        lines += block
    notes = ["  DAQP iterations per step p99 / max: " + ", ".join(
        f"{name} {span([rep[name]['iterations_p99'] for rep in timing], 1)} / "
        f"{span([rep[name]['iterations_max'] for rep in timing], 1)}" for name in timing[0]),
        "  NMPC preparation (linearisation + condensing + DAQP update) median wall: "
        + span([rep["NMPC + MHE"]["preparation_median_wall"] for rep in timing]) + " µs"]
    print("\n".join(notes), flush=True)
    lines += notes
    colds = [cold_states(cold) for _ in range(repeats)]
    data["T2"] = colds
    block = timing_table(f"T2 controller step from a cold start ({cold} random states)", colds, "step", "MPC")
    print("\n".join(block), flush=True)
    lines += block
    block, data["steady_state"] = steady_state_section(2.0 if args.quick else 4.0)
    print("\n".join(block), flush=True)
    lines += block
    block = c_export_section(n)
    print("\n".join(block), flush=True)
    lines += block
    block = targets(timing, data["steady_state"])
    print("\n".join(block), flush=True)
    lines += block
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "nmpc.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "nmpc.json", json.dumps(data, indent=1))
    print(f"\nwrote {RESULTS / 'nmpc.txt'} and .json")


if __name__ == "__main__":
    main()
