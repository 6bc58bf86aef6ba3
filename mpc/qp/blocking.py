"""Move blocking: the input plan held constant over blocks of samples, ``u = T z``.

A plan of N inputs in n_z blocks of lengths ``L_0 … L_{n_z-1}`` (summing to N) has n_z
decision variables instead of N: ``T`` (N, n_z) has a one in row k at the column of the block
that holds sample k. The prediction, the cost and the state rows still run over the N
samples; the input's box and rate rows are one per block (a block's samples share its value,
and its rate is the step from the previous block, or from the previous command for the first).
"""

from __future__ import annotations

from numbers import Integral
from typing import Any

import numpy as np

from mpc.errors import WeightError


def block_lengths(blocks: Any, N: int) -> tuple[int, ...] | None:
    """The block lengths (samples) of `blocks` over a horizon of `N` samples, or None for one
    input per sample (`blocks` None, or N blocks of one sample).

    Parameters
    ----------
    blocks
        None; an int n_z, 1 to N (N split into n_z blocks as equal as they come, the longer
        ones first); or a sequence of positive int lengths summing to N.
    N
        Horizon (samples).

    Returns
    -------
    tuple of int, or None
        The lengths, or None when every block is one sample long.

    Raises
    ------
    WeightError
        A count out of 1 … N or not an int, or lengths not positive ints or not summing to N.
    """
    if blocks is None:
        return None
    if isinstance(blocks, Integral) and not isinstance(blocks, (bool, np.bool_)):
        count = int(blocks)
        if not 1 <= count <= N:
            raise WeightError(f"blocks (the number of input blocks) must be 1 to N = {N}, got {count}")
        base, extra = divmod(N, count)
        lengths = tuple(base + 1 if j < extra else base for j in range(count))
    elif isinstance(blocks, (list, tuple, np.ndarray)):
        items = list(blocks)
        if not items or not all(isinstance(b, Integral) and not isinstance(b, (bool, np.bool_)) and b >= 1
                                for b in items):
            raise WeightError(f"blocks (block lengths, samples) must be positive integers, got {blocks!r}")
        lengths = tuple(int(b) for b in items)
        if sum(lengths) != N:
            raise WeightError(f"blocks (block lengths, samples) must sum to N = {N}, got {list(lengths)} "
                              f"(sum {sum(lengths)})")
    else:
        raise WeightError(f"blocks must be None, an int number of blocks or a sequence of block lengths summing "
                          f"to N = {N}, got {blocks!r}")
    return None if len(lengths) == N else lengths


def blocking_matrix(lengths: tuple[int, ...]) -> np.ndarray:
    """``T`` (N, n_z) of 0 and 1 with ``u = T z`` for blocks of `lengths` (samples)."""
    return np.repeat(np.eye(len(lengths)), lengths, axis=0)


def block_starts(lengths: tuple[int, ...]) -> np.ndarray:
    """The first sample of each block (n_z,)."""
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(int)


def shifted_blocks(lengths: tuple[int, ...]) -> np.ndarray:
    """Indices (n_z,) that shift a blocked plan by one sample and block it again: block j takes
    the value the plan ``u = T z`` has one sample after the block's start (the last block's
    value past the end), the warm start for the next sample."""
    owner = np.repeat(np.arange(len(lengths)), lengths)
    return owner[np.minimum(block_starts(lengths) + 1, owner.size - 1)]
