"""The ``lfjc-opt`` command line.

- `main`: the entry point; each package registers its subcommands through entry points.
- `util`: what every subcommand shares: option types, log and rig options, JSON output.
- `messages`: progress and warnings on standard error (``--quiet``).
- `commands`: the plant's subcommands, ``model`` and ``simulate``.
- `analyses`: ``model --bode --step --pzmap --damp``.
- `logs`: ``plot``, a recording's figure and summary.
"""
