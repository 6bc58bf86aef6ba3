"""Linear analysis of the plant.

- `properties`: poles, stability with its reason, system type, controllability, observability.
- `frequency`: transfer functions, Bode data, the resonance and anti-resonance.
- `report`: the handout's Assignment 2 model report.
"""
