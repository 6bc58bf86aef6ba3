"""``lfjc-opt model --bode --step --pzmap --damp``: the linear model's analyses, printed, as
JSON, or drawn in one figure (MATLAB's ``bode``, ``step``/``stepinfo``, ``pzmap``, ``damp``)."""

from __future__ import annotations

import argparse

import numpy as np

from lfjc_opt.cli.outputs import print_json, save_figure
from lfjc_opt.cli.rig_options import rig_from_source
from lfjc_opt.errors import ParameterError
from lfjc_opt.model.eom import INPUT_KINDS

#: The Bode diagram's frequency grid (Hz): from, to, points; the rig's modes lie near 3 Hz.
BODE_GRID = (0.05, 50.0, 600)


def add_analysis_options(p: argparse.ArgumentParser) -> None:
    """Add ``--bode``, ``--step``, ``--pzmap``, ``--damp``, ``--input``, ``--plot`` and ``--db``
    to the ``model`` parser `p`."""
    p.add_argument("--bode", action="store_true", help="the Bode diagram: resonance and anti-resonance with their gains")
    p.add_argument("--step", action="store_true", help="the step response: final value, rise and settling "
                                                      "time, overshoot per output")
    p.add_argument("--pzmap", action="store_true", help="the poles and each position's zeros")
    p.add_argument("--damp", action="store_true", help="the damping table: wn, zeta, time constant per pole")
    p.add_argument("--input", choices=INPUT_KINDS, default=None,
                   help="input of --bode, --step, --pzmap, --damp for a rig that states none (the handout's, a plain "
                   "rig file): the motor voltage, or the cart force (a lab model in volt units); default: voltage. "
                   "A rig file or preset that states its kind keeps it")
    p.add_argument("--plot", metavar="FILE", help="with --bode, --step or --pzmap: a figure of them")
    add_db_option(p)


def add_db_option(p: argparse.ArgumentParser) -> None:
    """Add ``--db`` to `p`: gains in dB re 1 m/V instead of the toolkit's m/V, printed and drawn."""
    p.add_argument("--db", action="store_true",
                   help="gains in dB re 1 m/V (or (m/s)/V) in the text and the figure; default: m/V (the JSON "
                   "always gives m/V)")


def wants_analyses(args: argparse.Namespace) -> bool:
    """Whether the parsed ``model`` command `args` asks for an analysis (else: the report).

    Raises
    ------
    ParameterError
        ``--plot`` without anything to draw.
    """
    if args.plot and not (args.bode or args.step or args.pzmap):
        raise ParameterError("--plot draws --bode, --step or --pzmap (the damping table is text only): give one")
    return bool(args.bode or args.step or args.pzmap or args.damp)


def print_analyses(args: argparse.Namespace) -> int:
    """The analyses the parsed ``model`` command `args` asks for: printed (or one JSON object)
    and, with ``--plot``, drawn; the exit status."""
    # The command's work, not its --help.
    from lfjc_opt.analysis.frequency import frequency_response, modes  # noqa: PLC0415
    from lfjc_opt.analysis.response import damp, pole_zero, step_response  # noqa: PLC0415
    from lfjc_opt.analysis.tables import (  # noqa: PLC0415
        bode_dict,
        damp_dict,
        format_bode,
        format_damp,
        format_pole_zero,
        format_step,
        pole_zero_dict,
        step_dict,
    )

    model = rig_from_source(args.params, args.input)
    params, kind = model.params, model.input
    low, high, count = BODE_GRID
    bode = frequency_response(params, np.geomspace(low, high, count), input=kind) if args.bode else None
    mode = modes(params, input=kind)
    step = step_response(params, input=kind) if args.step else None
    pz = pole_zero(params, input=kind) if args.pzmap else None
    rows = damp(params, input=kind) if args.damp else None
    sections = [(rows, format_damp, damp_dict, "damp"), (pz, format_pole_zero, pole_zero_dict, "pzmap"),
                (step, format_step, step_dict, "step")]
    if args.json:
        out = {key: as_dict(value) for value, _, as_dict, key in sections if value is not None}
        print_json(out | ({"bode": bode_dict(bode, mode)} if bode is not None else {}))
    else:
        texts = [as_text(value) for value, as_text, _, _ in sections if value is not None]
        print("\n".join(texts + ([format_bode(bode, mode, args.db)] if bode is not None else [])))
    if args.plot:
        from lfjc_opt.analysis.figures import model_figure  # noqa: PLC0415  (imports matplotlib)

        save_figure(model_figure(bode=bode, step=step, pz=pz, modes=mode,
                                 title=f"linear model of {model.description}", db=args.db), args.plot)
    return 0
