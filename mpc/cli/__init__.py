"""The mpc package's subcommands (registered through entry points).

- `closed_loop`: ``mpc``.  `robustness`: ``robustness``.
"""
