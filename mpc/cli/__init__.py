"""The mpc package's subcommands (registered through entry points).

- `closed_loop`: ``mpc``.  `robustness`: ``robustness``.  `export`: ``export``.
- `options`: the options that define an MPC, and the checks of the voltage limit and target.
"""
