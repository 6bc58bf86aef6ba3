"""The choices of a frequency-response estimate and fit, in a module of their own (no
import), so that the command line's help shows them without loading the fits;
:func:`estimation.frequency.measure.measure` and :func:`estimation.frequency.fit.frequency_fit`
check them."""

from __future__ import annotations

#: How `estimation.frequency.measure.measure` treats a log: by its input, as one sine, or as broadband.
FREQUENCY_METHODS = ("auto", "sine", "welch")
#: Parameters a frequency-domain fit may free (the linear model's; Coulomb friction has no
#: transfer function).
FREQUENCY_FREE = ("Mc", "Mc2", "Ks", "Beq1", "Beq2")
