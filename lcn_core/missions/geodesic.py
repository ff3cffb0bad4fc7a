"""How far a robot still has to swim round the obstacles: the shortest path over the free cells
of a mission's raster (8-connected, Dijkstra), from every cell to one waypoint. The mission
environment's shaping reads it (docs/missions.md, "Learning a mission"): a straight-line distance
would pay a robot for swimming at a wall between it and its waypoint."""

from __future__ import annotations

import numpy as np

NEIGHBOURS = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, 2**0.5), (1, -1, 2**0.5))  # each edge once


class FreeWater:
    """The free cells of a raster (``blocked[i, j]`` True where the robot may not be) as a graph."""

    def __init__(self, blocked: np.ndarray, cell: float) -> None:
        from scipy import sparse

        self.blocked, self.cell = blocked, cell
        n, m = blocked.shape
        index = np.arange(n * m).reshape(n, m)
        rows, cols, lengths = [], [], []
        for di, dj, length in NEIGHBOURS:  # di >= 0 always; dj may be -1
            i0, i1 = slice(0, n - di), slice(di, n)
            j0, j1 = (slice(0, m - dj), slice(dj, m)) if dj >= 0 else (slice(-dj, m), slice(0, m + dj))
            free = ~blocked[i0, j0] & ~blocked[i1, j1]
            rows.append(index[i0, j0][free])
            cols.append(index[i1, j1][free])
            lengths.append(np.full(int(free.sum()), length * cell))
        self.graph = sparse.csr_matrix(
            (np.concatenate(lengths), (np.concatenate(rows), np.concatenate(cols))), shape=(n * m, n * m)
        )
        from scipy import ndimage

        # a blocked cell's nearest free cell: a robot whose middle rounds onto a blocked cell
        # without touching anything reads its way from there, not a jump to "no way"
        gap, self._nearest_free = ndimage.distance_transform_edt(blocked, return_indices=True)
        self._gap = gap * cell

    def distances_to(self, x: float, y: float) -> np.ndarray:
        """(n, m): the shortest swim from each cell to the free cell nearest (x, y); where no
        way leads, the longest way that does plus the raster's width (a pocket the robot
        cannot leave is no nearer for being close); a blocked cell, its nearest free cell's
        and the gap to it."""
        from scipy.sparse.csgraph import dijkstra

        n, m = self.blocked.shape
        i, j = int(np.clip(round(x / self.cell), 0, n - 1)), int(np.clip(round(y / self.cell), 0, m - 1))
        if self.blocked[i, j]:
            free = np.argwhere(~self.blocked)
            i, j = free[np.argmin(np.hypot(free[:, 0] - i, free[:, 1] - j))]
        far = dijkstra(self.graph, directed=False, indices=int(i * m + j)).reshape(n, m)
        reachable = np.isfinite(far)
        far[~reachable & ~self.blocked] = far[reachable].max() + n * self.cell
        ni, nj = self._nearest_free
        return np.where(self.blocked, far[ni, nj] + self._gap, far)
