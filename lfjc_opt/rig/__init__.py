"""The physical rig.

- `parameters`: every physical value in SI units (`Parameters`), the handout's defaults, JSON files.
- `sampling`: rigs drawn around a nominal one (from a covariance, from a box), physically truncated.
- `rig_model`: a rig with the input kind its values mean and its input limit (`RigModel`), its JSON form.
- `fit_info`: what a fitted model came from and promises (`FitInfo`, the file's ``"fit"`` entry).
- `presets`: the named rigs (`handout`, `lab`).
- `model_files`: reading a rig by name, a preset's or a file's (`load_model`).
"""
