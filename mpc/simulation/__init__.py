"""Closed-loop simulation.

- `closed_loop`: the continuous plant, a sampled controller, amplifier and encoders.
- `metrics`: the step-response figures a lab report needs.
- `plotting`: the figure of closed-loop runs.
- `records`: runs as tables of columns, written as CSV, ``.mat`` or JSON.
"""
