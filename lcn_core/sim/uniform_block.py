"""One step's block of uniforms drawn in column slices on several threads, bit for bit as one
``generator.random((rows, n))`` call draws it.

Why: the vector env draws a ``(draws, n)`` block each step from one generator, and drawing it
was the largest part of a step that ran on one thread (0.4 ms of 3.3 at 65,536 envs). The block
is row-major, so row ``r``'s element ``e`` is the stream's ``(r n + e)``-th double; ``random``
takes exactly one 64-bit output per double and PCG64 can jump ahead (``advance``), so a thread
can draw columns ``lo:hi`` of every row from a copy of the generator moved to ``r n + lo``. The
generator itself jumps past the block at once, keeping the 32-bit half ``integers`` may have
buffered (``advance`` clears it; a sequential draw of doubles does not).
"""

from __future__ import annotations

import numpy as np
from numpy.random import PCG64, Generator


class UniformBlock:
    """The next ``(rows, n)`` uniforms of ``generator``, which is moved past them on creation;
    :meth:`fill` draws any columns of it, from any thread."""

    def __init__(self, generator: Generator, rows: int, n: int) -> None:
        if not self.supported(generator):
            raise TypeError(f"needs a PCG64 generator; got {type(generator.bit_generator).__name__}")
        bits = generator.bit_generator
        self.rows, self.n = rows, n
        self._start = bits.state
        bits.advance(rows * n)
        moved = bits.state
        moved["has_uint32"], moved["uinteger"] = self._start["has_uint32"], self._start["uinteger"]
        bits.state = moved

    @staticmethod
    def supported(generator: Generator) -> bool:
        return type(generator.bit_generator) is PCG64

    def fill(self, out: np.ndarray, lo: int, hi: int) -> None:
        """``out[:, lo:hi]`` (``out`` a C-ordered (rows, n) float64 array) as the block's."""
        if hi <= lo:
            return
        for row in range(self.rows):
            bits = PCG64()
            bits.state = self._start
            bits.advance(row * self.n + lo)
            Generator(bits).random(out=out[row, lo:hi])
