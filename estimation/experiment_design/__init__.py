"""Optimal experiment design: the input that best determines the parameters.

- `optimal`: `design`, D-, A- or E-optimal inputs within the rig's limits, solved by IPOPT.
- `fisher`: Fisher information of a driven experiment, from the fit's sensitivities.
- `excitation`: standard inputs (PRBS, chirp, square) scaled to the largest amplitude within limits.
- `result`: the designed experiment (`Design`) and the rig sets a robust design averages over.
- `options`: the choices of a design's options (criteria, parametrisations, the standard inputs compared).
- `plotting`: the design's figure: input, predicted motion and limits, the standard inputs compared.
"""
