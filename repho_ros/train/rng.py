"""A torch random stream of one's own: code that draws from torch's global CPU generator (network
initialisation, rsl_rl's action sampling) runs inside :meth:`TorchRNG.active`, so two refiners in one
process never take each other's draws and the caller's stream is left as it was."""

from __future__ import annotations

import contextlib

import torch


class TorchRNG:
    """A seeded torch CPU random stream, swapped in for torch's global generator within :meth:`active`.

    Args:
        seed: seeds the stream (the same stream as ``torch.manual_seed(seed)`` starts).

    Attributes:
        state: the generator state (uint8 tensor, torch's ``get_rng_state()`` layout) the next
            :meth:`active` block starts from; checkpoints save and restore it.
    """

    def __init__(self, seed: int):
        self.state = torch.Generator().manual_seed(int(seed)).get_state()

    @contextlib.contextmanager
    def active(self):
        """Within the block torch's global CPU generator continues this stream; at exit the stream keeps
        where it got to and the global generator is back where it was (``torch.random.fork_rng``)."""
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self.state)
            try:
                yield self
            finally:
                self.state = torch.get_rng_state()
