"""torch's thread count, set by each task that trains or evaluates a network."""

from __future__ import annotations

__all__ = ["set_threads"]


def set_threads(n: int) -> None:
    """Use ``n`` (at least 1) torch threads in this process from now on.

    A task sets it first, so that its result does not depend on the process it runs in
    or on what ran there before (a reduction's order follows the thread count).
    """
    import torch

    torch.set_num_threads(max(1, n))
