"""Models from elsewhere for the controllers: a rig file or preset by its name (python-control's
models are brought into the rig's coordinates by :mod:`lfjc_opt.rig.control_models`, which the
simulators share)."""

from __future__ import annotations

import os

from lfjc_opt.errors import ParameterError
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.presets import PRESETS
from lfjc_opt.rig.rig_model import RigModel
from mpc.errors import ModelError


def model_file(source: str | os.PathLike) -> RigModel:
    """The rig of the file or preset `source` (:func:`lfjc_opt.load_model`).

    Raises
    ------
    ModelError
        When `source` is neither a preset nor a readable rig file (the cause in the message).
    """
    try:
        return load_model(source)
    except ParameterError as exc:
        raise ModelError(f"model {str(source)!r} is neither a preset ({', '.join(PRESETS)}) nor a readable rig "
                         f"file: {exc}") from exc
