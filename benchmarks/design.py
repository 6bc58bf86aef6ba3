"""Benchmark: the optimal experiment against PRBS, chirp and square waves under the same limits.

For the handout's rig, a 10 s run at 1 kHz, |Vm| <= 10 V and both carts within ±(0.3 - 0.02) m,
it designs a D-optimal input (20 ms holds) for Ks, Beq1, Beq2 and compares it with standard
inputs, each scaled to the largest amplitude that keeps the carts inside the same limits:

- predicted: the Cramér-Rao bound (`estimation.information`, the fit's own sensitivities);
- measured: the spread of `estimation.fit` over 50 seeds of simulated logs with the realistic
  sensor model (2e-5 m noise, then the encoders' 22.75 µm quantisation; `lfjc_opt.Sensor`),
  each fit started 5 % away from the truth, weighted by the sensor's noise level;

for two sets of limits: the track and voltage only, and the same with the spring's deflection
held within ±30 mm (a gentler run). Then the A and E criteria, the multisine and the robust
design (the criterion averaged over the corners of a ±20 % box) in the first limits, each with
its time and its precision over the box. Prints the D criterion's
geometric mean ``det(F)^(1/p)`` (measured: ``det(cov_rel)^(-1/p)``), the worst relative standard
deviation, their ratios to the best standard input, the agreement of measured and predicted
standard deviations, and the design's time (CPU and wall), and writes them to
``benchmarks/results/design.txt`` and ``design.json`` (atomically). Run:
``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/design.py``.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimation import box_rigs, design, fit, information, scaled_input, to_parameters
from estimation.experiment_design.fisher import sensor_noise  # noqa: E402
from estimation.experiment_design.options import STANDARD_VARIANTS  # noqa: E402
from lfjc_opt import Log, Parameters, Sensor  # noqa: E402
from lfjc_opt.io.files import atomic_write_text  # noqa: E402
from lfjc_opt.rig.limits import Limits
from lfjc_opt.simulation.plant import simulate_states  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
FREE = ("Ks", "Beq1", "Beq2")
DURATION, TS, HOLD = 10.0, 1e-3, 0.02
SEEDS = 50
#: Each standard input in the settings a user would try (the same as ``design --compare``); the best
#: of each family goes on to the seeds.
STANDARD = STANDARD_VARIANTS
SCENARIOS = {"track and voltage limits": None, "and deflection within ±30 mm": 0.03}


def monte_carlo(params: Parameters, vm: np.ndarray) -> dict:
    """Fits of `SEEDS` noisy logs of the rig `params` under the input `vm`: the estimates' spread."""
    t = np.arange(vm.size) * TS
    states = simulate_states(params, t, vm)
    noise = sensor_noise(params)
    start = to_parameters(params, {n: 1.05 * getattr(params, n) for n in FREE})
    estimates, failed = [], 0
    for seed in range(SEEDS):
        y = Sensor().measure(states[:, :2], params, np.random.default_rng(1000 + seed))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = fit(Log(t=t, vm=vm, xc=y[:, 0], x2=y[:, 1]), params, FREE, noise=noise, start=start)
        if not result.converged:
            failed += 1
            continue
        estimates.append([result.estimates[n] / getattr(params, n) for n in FREE])
    rel = np.asarray(estimates)
    cov = np.cov(rel.T)
    return {"relative_std": dict(zip(FREE, np.sqrt(np.diag(cov)).tolist())),
            "d_value": float(np.linalg.det(cov) ** (-1 / len(FREE))),
            "worst_relative_std": float(np.sqrt(np.max(np.diag(cov)))),
            "bias_relative": dict(zip(FREE, (rel.mean(axis=0) - 1).tolist())), "failed": failed}


def scenario(params: Parameters, deflection: float | None, lines: list[str]) -> dict:
    """Design, standard inputs and the seeds for one set of limits; appends the report to `lines`."""
    limits = Limits.for_rig(params, deflection_max=deflection)
    cpu, wall = time.process_time(), time.perf_counter()
    optimal = design(params, FREE, DURATION, TS, hold=HOLD, deflection_max=deflection)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    inputs = {"designed (D-optimal, 20 ms holds)": (optimal.vm, float(np.max(np.abs(optimal.vm))))}
    for label, (kind, options) in STANDARD.items():
        inputs[label] = scaled_input(kind, params, limits, DURATION, TS, **options)
    predicted = {label: information(vm, params, FREE, Ts=TS) for label, (vm, _) in inputs.items()}
    families = {}
    for label, info in predicted.items():
        family = label.split()[0]
        if family != "designed" and (family not in families or info.d_value > predicted[families[family]].d_value):
            families[family] = label
    chosen = ["designed (D-optimal, 20 ms holds)"] + list(families.values())
    measured = {label: monte_carlo(params, inputs[label][0]) for label in chosen}
    standard = [k for k in predicted if k in STANDARD]  # predicted: the best of every variant
    best_d = max(predicted[k].d_value for k in standard)
    best_worst = min(predicted[k].worst_relative_stderr for k in standard)
    best_d_mc = max(measured[k]["d_value"] for k in families.values())
    best_worst_mc = min(measured[k]["worst_relative_std"] for k in families.values())
    d = predicted[chosen[0]]
    lines += [f"== limits: |Vm| <= {limits.u_max:g} V, |xc|, |x2| <= {1e3 * limits.position:.0f} mm"
              + (f", |xc - x2| <= {1e3 * deflection:.0f} mm" if deflection else "") + " ==",
              f"design: {optimal.status} after {optimal.iterations} IPOPT iterations, {cpu:.1f} s CPU "
              f"({wall:.1f} s wall) for {DURATION:g} s at {1 / TS:.0f} Hz with {1e3 * HOLD:.0f} ms holds "
              f"(target < 60 s: {'yes' if wall < 60 else 'NO'}); information summed on a {1e3 * optimal.grid_step:g} ms "
              f"grid, largest std difference from the 1 kHz one {100 * optimal.grid_error:.3f} %",
              f"{'input':36s} {'amp (V)':>8s} {'peak defl':>9s} {'D pred':>10s} {'D seeds':>10s} "
              f"{'worst rel std pred':>19s} {'seeds':>9s}   seeds/pred std " + " ".join(f"{n:>6s}" for n in FREE)]
    for label, (vm, amplitude) in inputs.items():
        info = predicted[label]
        states = simulate_states(params, np.arange(vm.size) * TS, vm)
        defl = np.max(np.abs(states[:, 0] - states[:, 1]))
        row = f"{label:36s} {amplitude:8.2f} {1e3 * defl:7.1f}mm {info.d_value:10.3e} "
        if label in measured:
            mc = measured[label]
            agree = [mc["relative_std"][n] / info.relative_stderr[n] for n in FREE]
            row += (f"{mc['d_value']:10.3e} {100 * info.worst_relative_stderr:17.5f} % {100 * mc['worst_relative_std']:7.5f} %"
                    f"   {' '.join(f'{a:6.2f}' for a in agree)}" + (f"  ({mc['failed']} fits failed)" if mc["failed"] else ""))
        else:
            row += f"{'':10s} {100 * info.worst_relative_stderr:17.5f} %"
        lines.append(row)
    ratios = {"d_predicted": d.d_value / best_d, "worst_predicted": best_worst / d.worst_relative_stderr,
              "d_seeds": measured[chosen[0]]["d_value"] / best_d_mc,
              "worst_seeds": best_worst_mc / measured[chosen[0]]["worst_relative_std"]}
    agreement = max(abs(measured[k]["relative_std"][n] / predicted[k].relative_stderr[n] - 1) for k in chosen for n in FREE)
    lines += [f"designed vs the best standard input: D geometric mean x{ratios['d_predicted']:.1f} predicted, "
              f"x{ratios['d_seeds']:.1f} over {SEEDS} seeds (target >= 2: "
              f"{'yes' if min(ratios['d_predicted'], ratios['d_seeds']) >= 2 else 'NO'}); worst relative std "
              f"x{ratios['worst_predicted']:.1f} lower predicted, x{ratios['worst_seeds']:.1f} over the seeds (target >= 1.5: "
              f"{'yes' if min(ratios['worst_predicted'], ratios['worst_seeds']) >= 1.5 else 'NO'})",
              f"seeds vs prediction: largest std difference {100 * agreement:.1f} % (target <= 20 %: "
              f"{'yes' if agreement <= 0.2 else 'NO'}; a std over {SEEDS} seeds is itself uncertain by about "
              f"{100 / np.sqrt(2 * (SEEDS - 1)):.0f} %)", ""]
    return {"limits": {"v_max": limits.u_max, "position": limits.position, "deflection_max": deflection},
            "design": {"status": optimal.status, "iterations": optimal.iterations, "cpu_s": cpu, "wall_s": wall,
                       "grid_error": optimal.grid_error},
            "predicted": {k: v.to_dict() for k, v in predicted.items()}, "amplitude": {k: a for k, (_, a) in inputs.items()},
            "seeds": measured, "ratios": ratios, "agreement": agreement}


def other_settings(params: Parameters, lines: list[str]) -> dict:
    """The A and E criteria, the multisine and the robust design (box ±20 % on Ks, Beq1, Beq2):
    time, and precision against the best standard input; the robust design also over the box."""
    limits = Limits.for_rig(params)
    standard = [information(scaled_input(kind, params, limits, DURATION, TS, **options)[0], params, FREE)
                for kind, options in STANDARD.values()]
    best_d, best_worst = max(i.d_value for i in standard), min(i.worst_relative_stderr for i in standard)
    rigs = box_rigs(params, FREE, 0.2)
    settings = {"D": {}, "A": {"criterion": "A"}, "E": {"criterion": "E"},
                "D, multisine 0.2-10 Hz": {"parametrisation": "multisine"}, "D, robust (box ±20 %, 8 rigs)": {"rigs": rigs}}
    lines += [f"== other settings, same run and limits as the first table ({len(rigs)} box corners for the robust columns) ==",
              f"{'setting':32s} {'CPU s':>6s} {'wall s':>7s} {'iters':>5s} {'D / best std':>12s} {'worst / best std':>16s} "
              f"{'box: mean log D':>15s} {'box: worst rel std':>18s}"]
    out = {}
    for label, options in settings.items():
        cpu, wall = time.process_time(), time.perf_counter()
        result = design(params, FREE, DURATION, TS, hold=HOLD, **options)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        box = [information(result.vm, rig, FREE) for rig in rigs]
        row = {"cpu_s": cpu, "wall_s": wall, "iterations": result.iterations,
               "d_ratio": result.information.d_value / best_d,
               "worst_ratio": best_worst / result.information.worst_relative_stderr,
               "box_mean_log_d": float(np.mean([np.log(i.d_value) for i in box])),
               "box_worst_relative_std": max(i.worst_relative_stderr for i in box)}
        out[label] = row
        lines.append(f"{label:32s} {cpu:6.1f} {wall:7.1f} {result.iterations:5d} {row['d_ratio']:11.1f}x "
                     f"{row['worst_ratio']:15.1f}x {row['box_mean_log_d']:15.3f} {100 * row['box_worst_relative_std']:16.5f} %")
    lines.append("")
    return out


def main() -> None:
    """Run both scenarios and the other settings, print the report and write the results."""
    params = Parameters.handout()
    lines = [f"Experiment design vs standard inputs: handout rig, free {', '.join(FREE)}, {DURATION:g} s at "
             f"{1 / TS:.0f} Hz, sensor noise 2e-5 m + encoder quantisation; {SEEDS} seeds per input", ""]
    results = {name: scenario(params, deflection, lines) for name, deflection in SCENARIOS.items()}
    results["other settings"] = other_settings(params, lines)
    print("\n".join(lines))
    RESULTS.mkdir(exist_ok=True)
    atomic_write_text(RESULTS / "design.txt", "\n".join(lines) + "\n")
    atomic_write_text(RESULTS / "design.json", json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
