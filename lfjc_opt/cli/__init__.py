"""The ``lfjc-opt`` command line.

- `main`: the entry point; each package registers its subcommands through entry points.
- `rig_options`: ``--params`` and the rigs it names.
- `log_options`: ``--columns``, ``--units``, ``--start``, ``--stop`` and reading the logs.
- `outputs`: output files checked before the work, the replaced-file note, folders, figures, JSON.
- `tables`: results as aligned tables with units, or as JSON (``--json``).
- `argtypes`: argparse converters for numbers.
- `values`: comma lists and ``name=value`` maps.
- `messages`: progress (bars of counted work: ``--progress``) and warnings on standard error (``--quiet``).
- `commands`: the plant's subcommands, ``model`` and ``simulate``.
- `analyses`: ``model --bode --step --pzmap --damp``.
- `logs`: ``plot``, a recording's figure and summary.
"""
