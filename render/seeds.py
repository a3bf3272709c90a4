"""Seeds: one root ``seed`` per config, ``SeedSequence([seed, frame_index])`` per frame.

The frame's sequence spawns two children: the first gives the Mitsuba
sampler seeds (one per render pass), the second the sensor-noise
``numpy.random.Generator``. A dataset's sampled values come from the third
child, one grandchild per varied key (so adding a key changes no other
key's values). Nothing depends on which worker renders a frame.
"""

from __future__ import annotations

import zlib

import numpy as np


class FrameSeeds:
    """The random streams of one frame.

    Parameters
    ----------
    seed : int
        The config's root seed.
    frame_index : int
        0 for a single image; the frame number in a dataset.
    camera_index : int
        The camera of a rig (0 for a single camera): camera ``i > 0`` draws from
        ``SeedSequence([seed, frame_index, i])``, so every camera of a rig sees
        the same instant with noise of its own.
    """

    def __init__(self, seed: int, frame_index: int = 0, camera_index: int = 0):
        self.seed, self.frame_index = int(seed), int(frame_index)
        # a rig's first camera has the frame's own streams; camera i > 0 its own, independent ones
        entropy = [self.seed, self.frame_index] + ([int(camera_index)] if camera_index else [])
        render_ss, noise_ss = np.random.SeedSequence(entropy).spawn(2)
        self._render_ss, self._noise_ss = render_ss, noise_ss

    def mitsuba(self, passes: int) -> list[int]:
        """``passes`` uint32 seeds for Mitsuba's sampler (a prefix-stable list)."""
        return [int(s) for s in self._render_ss.generate_state(max(1, passes), np.uint32)]

    @property
    def frame_seed(self) -> int:
        """The first pass's sampler seed, recorded in the frame's JSON."""
        return self.mitsuba(1)[0]

    def vary_rng(self, key: str) -> np.random.Generator:
        """The Generator for a dataset's varied ``key`` in this frame.

        Child 2 of the frame's sequence, grandchild ``crc32(key)``: the same
        whoever draws it, and in any order.
        """
        entropy = [self.seed, self.frame_index]
        return np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(2, zlib.crc32(key.encode("utf-8")))))

    def ghost_rng(self) -> np.random.Generator:
        """The Generator of the ghost pass's ray jitter in this frame (child 3 of the frame's sequence)."""
        return np.random.default_rng(np.random.SeedSequence([self.seed, self.frame_index], spawn_key=(3,)))

    def noise_rng(self) -> np.random.Generator:
        """A fresh Generator for the temporal sensor noise of this frame."""
        return np.random.default_rng(self._noise_ss)
