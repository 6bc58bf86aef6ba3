"""What is read off a log before any fit.

- `noise`: the noise level of a sampled signal (to weight residuals, threshold peaks).
- `states`: state estimates (velocities) from logged positions, and positions from velocities.
- `stops`: carts held by a stop or an obstruction (not by friction), found in a log.
"""
