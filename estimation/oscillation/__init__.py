"""Closed-form identification from a free oscillation (the handout's Assignment 3).

- `closed_form`: the handout's ``Identify(p1, p2, Period)``: peak ratio and period to Ks, Beq2.
- `peaks`: every peak of a logged free oscillation, the log-decrement regression over them.
"""
