"""The estimation package's subcommands (registered through entry points).

- `fit`: ``identify``, ``free-oscillation`` and ``fit``.
- `frequency`: ``bode``.  `design`: ``design``.  `compare`: ``compare``.
"""
