"""Closed-loop simulation.

- `loop`: the continuous plant, a sampled controller, amplifier and encoders.
- `metrics`: the step-response figures a lab report needs.
- `violations`: how far a run went past each limit (samples over, peak excess).
- `plotting`: the figure of closed-loop runs, with the limits drawn and the violations counted.
- `records`: runs as tables of columns, written as CSV, ``.mat`` or JSON; `options`: those formats.
"""
