"""The names of the fit recipes ``lfjc-opt fit --cv`` compares, with what each is, in a module
of their own (importing only the rig's parameter names), so that the command line's help lists
them without loading the fits; :mod:`estimation.selection.candidates` holds the recipes' options."""

from __future__ import annotations

from lfjc_opt.rig.parameters import RESIDUAL_FIELDS

#: The Stribeck velocity (m/s) of the ``"stribeck"`` recipe, both carts: the speed over which a
#: cart's breakaway excess decays to its Coulomb level. Of 20, 30, 50, 80 and 120 mm/s on the
#: shared runs' held-out groups, 50 and 80 mm/s score alike (within 0.1 points) and best; at
#: 30 mm/s and below the excess ends at 0 (a decay within the encoders' velocity resolution per
#: sample acts at stick and slip only), at 120 mm/s it is a viscous term.
STRIBECK_VELOCITY = 0.05

#: Most worker processes of a cross-validation's own pool per core; it starts one per chain of
#: fits (``estimation.selection.crossval.chained``) up to that. The fits are CPU-bound and a
#: few hundred MB each: run at once, the chains share the cores evenly and none waits for
#: another to end, and on cores that other work shares they take a larger share of them
#: (leave-one-run-out on the README's lab set, five chains: 52.1 s wall on 2 cores, against
#: 53.3 s with four workers; the README's own folds make four chains).
WORKERS_PER_CORE = 3

#: Name -> what the recipe is, in the order :func:`estimation.selection.candidates.recipe_candidates`
#: lists them.
RECIPES = {
    "stick-slip": "prediction-error fit over 0.2 s windows with the stick-slip law (a cart at rest holds until "
                  "its breakaway force), the spring zero x2_offset free, every output weighed by its noise level, "
                  "up to 4 starts until one gives a usable fit",
    "saturation": "stick-slip's fit with the amplifier's saturation u_sat free (the command level where the "
                  "response stops growing, identified from the data)",
    "stribeck": "stick-slip's fit with each cart's breakaway excess dFstatic1, dFstatic2 free, decaying over "
                f"{STRIBECK_VELOCITY * 1e3:g} mm/s (v_stribeck): friction that falls from its level at rest as the "
                "cart speeds up",
}

#: Name -> what it is: the candidates fitted only when none of ``RECIPES`` gives a usable fit on
#: every fold (another friction law, for a rig the stick-slip family cannot fit). It loses
#: wherever it was measured (on the shared runs 71.4 % held out against 72.2-73.5 %; no
#: synthetic rig of the benchmarks picks it), so the usual command does not spend its folds on it.
FALLBACK_RECIPES = {
    "smooth-coulomb": "stick-slip's fit with the smooth Coulomb law (its sign smoothed over 5 mm/s, RK4)",
}

#: Name -> (what it is, the extended model's terms it frees besides stick-slip's): the optional
#: candidates, in the order they are listed after ``RECIPES``.
EXTENDED_RECIPES: dict[str, tuple[str, tuple[str, ...]]] = {
    "per-direction": ("stick-slip with each cart's Coulomb level free per direction (Fcoul ± dFcoul)",
                      ("dFcoul1", "dFcoul2")),
    "cubic-spring": ("stick-slip with the spring's cubic term Ks3 free", ("Ks3",)),
    "track-force": ("stick-slip with a position-dependent force on each cart (-Ktrack x) free",
                    ("Ktrack1", "Ktrack2")),
    "residual-force": ("stick-slip with a small residual force on each cart free: fixed bumps of its velocity at "
                       "30 and 100 mm/s, 4 weights with a Gaussian prior at 0 (sd: the cart's typical Coulomb level)",
                       RESIDUAL_FIELDS),
}
