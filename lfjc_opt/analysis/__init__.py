"""Linear analysis of the plant.

- `properties`: poles, stability with its reason, system type, controllability, observability.
- `frequency`: transfer functions, Bode data, the resonance and anti-resonance.
- `response`: step response with its figures, damping table, poles and zeros.
- `tables`: those analyses as text and JSON.  `figures`: their figure (Bode, step, pole-zero map).
- `report`: the handout's Assignment 2 model report.
"""
