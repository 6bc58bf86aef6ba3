"""The physical rig.

- `parameters`: every physical value in SI units (`Parameters`), the handout's defaults, JSON files.
- `sampling`: rigs drawn around a nominal one (from a covariance, from a box), physically truncated.
- `models`: a rig with the input kind its values mean (`RigModel`), rig files that say it, presets (`handout`, `lab`).
"""
