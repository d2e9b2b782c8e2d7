"""Box partitions of the state space: a uniform base grid whose cells split like a quadtree.

A :class:`Partition` covers a domain box with a uniform grid of closed base cells; each base
cell holds one or more *leaves* (closed boxes with disjoint interiors, covering it), and
:meth:`Partition.split` replaces a leaf by its ``2^d`` halves.  :meth:`Partition.candidates`
finds, for many query boxes at once, every leaf whose closed box meets the query's closed
box: the candidate successor cells of a successor box.  Everything outside the domain is no
leaf at all; the abstraction sends the mass that lands there to its "unknown" sink.
"""

from __future__ import annotations

import numpy as np

from ltlsynth.errors import CheckError

__all__ = ["MAX_LEAVES", "Partition"]

#: The most leaves a partition may hold (a hard limit beside the caller's budget).
MAX_LEAVES = 2_000_000
#: The most (query, base cell) pairs one candidates call may enumerate.
MAX_PAIRS = 50_000_000


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    offsets = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(np.asarray(starts, dtype=np.int64), counts) + offsets


class Partition:
    """Leaves over a uniform base grid (module docstring).

    ``origin``, ``size``, ``shape``: the base grid's corner, cell size and cell counts per
    dimension.  ``lo``, ``hi``: ``float64[K, d]`` leaf boxes; ``base``: each leaf's base cell
    (row-major index); ``depth``: how often it was split.
    """

    def __init__(self, origin: np.ndarray, size: np.ndarray, shape: np.ndarray) -> None:
        self.origin = np.asarray(origin, dtype=np.float64).reshape(-1)
        self.size = np.asarray(size, dtype=np.float64).reshape(-1)
        self.shape = np.asarray(shape, dtype=np.int64).reshape(-1)
        d = len(self.origin)
        if not (len(self.size) == len(self.shape) == d >= 1):
            raise CheckError("partition: origin, size and shape need one entry per dimension")
        if not (np.isfinite(self.origin).all() and np.isfinite(self.size).all()):
            raise CheckError("partition: the domain must be finite")
        if bool((self.size <= 0).any() or (self.shape < 1).any()):
            raise CheckError("partition: cell sizes must be positive and counts at least 1")
        total = int(np.prod(self.shape))
        if total > MAX_LEAVES:
            raise CheckError(f"partition: {total} base cells, over the limit of {MAX_LEAVES}")
        self.d = d
        idx = np.indices(tuple(self.shape.tolist())).reshape(d, -1).T  # row-major
        self.lo = self.origin + idx * self.size
        self.hi = self.origin + (idx + 1) * self.size
        # The last cell ends exactly at the domain's far edge.
        self.base = np.arange(total, dtype=np.int64)
        self.depth = np.zeros(total, dtype=np.int64)
        self._index()

    @property
    def num_leaves(self) -> int:
        """The number of leaves."""
        return len(self.lo)

    @property
    def domain(self) -> tuple[np.ndarray, np.ndarray]:
        """The closed domain box."""
        return self.origin.copy(), self.origin + self.shape * self.size

    def _index(self) -> None:
        order = np.argsort(self.base, kind="stable")
        counts = np.bincount(self.base, minlength=int(np.prod(self.shape)))
        self._base_ptr = np.concatenate([[0], np.cumsum(counts)])
        self._base_leaf = order

    def split(self, leaves: np.ndarray) -> np.ndarray:
        """Halve each given leaf in every dimension; return the old-to-new map of kept leaves.

        The returned array maps each old leaf to its new index, or ``-1`` where it was split
        (its children are appended after the kept leaves).
        """
        leaves = np.unique(np.asarray(leaves, dtype=np.int64))
        if leaves.size == 0:
            return np.arange(self.num_leaves)
        k = self.num_leaves
        if k + leaves.size * ((1 << self.d) - 1) > MAX_LEAVES:
            raise CheckError(f"partition: splitting would pass {MAX_LEAVES} leaves")
        keep = np.ones(k, dtype=bool)
        keep[leaves] = False
        mid = (self.lo[leaves] + self.hi[leaves]) / 2
        corners = np.indices((2,) * self.d).reshape(self.d, -1).T  # [2^d, d]
        c_lo = np.where(corners[None] == 0, self.lo[leaves][:, None], mid[:, None])
        c_hi = np.where(corners[None] == 0, mid[:, None], self.hi[leaves][:, None])
        nc = corners.shape[0]
        old_to_new = np.full(k, -1, dtype=np.int64)
        old_to_new[keep] = np.arange(int(keep.sum()))
        self.lo = np.concatenate([self.lo[keep], c_lo.reshape(-1, self.d)])
        self.hi = np.concatenate([self.hi[keep], c_hi.reshape(-1, self.d)])
        self.base = np.concatenate([self.base[keep], np.repeat(self.base[leaves], nc)])
        self.depth = np.concatenate([self.depth[keep], np.repeat(self.depth[leaves] + 1, nc)])
        self._index()
        return old_to_new

    def candidates(self, qlo: np.ndarray, qhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(ptr, leaf)``: for query ``m`` the leaves ``leaf[ptr[m]:ptr[m+1]]`` whose
        closed boxes meet the closed box ``[qlo[m], qhi[m]]``, in increasing order."""
        qlo = np.asarray(qlo, dtype=np.float64).reshape(-1, self.d)
        qhi = np.asarray(qhi, dtype=np.float64).reshape(-1, self.d)
        m = len(qlo)
        # Conservative base-index ranges (a little wider than needed; the exact test below
        # drops what does not meet).
        f_lo = np.floor((qlo - self.origin) / self.size - 1e-9)
        f_hi = np.floor((qhi - self.origin) / self.size + 1e-9)
        i0 = np.clip(f_lo, 0, self.shape - 1).astype(np.int64)
        i1 = np.clip(f_hi, 0, self.shape - 1).astype(np.int64)
        outside = np.asarray(
            ((f_hi < 0) | (f_lo > self.shape - 1)).any(axis=1) | (qhi < qlo).any(axis=1)
        )
        cnt = np.where(outside[:, None], 0, i1 - i0 + 1)
        per = np.prod(cnt, axis=1)
        if int(per.sum()) > MAX_PAIRS:
            raise CheckError("partition: a successor box covers too many cells")
        q = np.repeat(np.arange(m), per)
        t = _ranges(np.zeros(m, dtype=np.int64), per)
        # mixed-radix decomposition of t over cnt[q] (last dimension fastest)
        flat = np.zeros(len(q), dtype=np.int64)
        stride = 1
        rem = t.copy()
        coords = np.empty((len(q), self.d), dtype=np.int64)
        for k in range(self.d - 1, -1, -1):
            c = cnt[q, k]
            coords[:, k] = i0[q, k] + rem % np.maximum(c, 1)
            rem //= np.maximum(c, 1)
        for k in range(self.d - 1, -1, -1):
            flat += coords[:, k] * stride
            stride *= int(self.shape[k])
        # expand base cells to their leaves
        nl = self._base_ptr[flat + 1] - self._base_ptr[flat]
        qq = np.repeat(q, nl)
        leaf = self._base_leaf[_ranges(self._base_ptr[flat], nl)]
        meet = np.all((self.lo[leaf] <= qhi[qq]) & (self.hi[leaf] >= qlo[qq]), axis=1)
        qq, leaf = qq[meet], leaf[meet]
        order = np.lexsort((leaf, qq))
        qq, leaf = qq[order], leaf[order]
        ptr = np.concatenate([[0], np.cumsum(np.bincount(qq, minlength=m))])
        return ptr.astype(np.int64), leaf.astype(np.int64)
