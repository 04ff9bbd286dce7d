"""A sparse LU whose pattern is fixed: the pattern and its fill once per MDP, the values per record.

Every policy's P_π has its nonzeros inside one pattern (the uniform policy's), so the pattern of the factors
is worked out once (`symbolic`: the symbolic Cholesky factor of the symmetrised pattern, which holds the L
and U of any values when no pivoting is done); a record only writes values into fixed slots, factors them in
place and solves. The factors share the filled pattern, one CSR (ptr, idx sorted within a row, diag: where
each row's diagonal sits): L strictly left of the diagonal (unit diagonal, not stored), U from the diagonal
on. Gaussian elimination without pivoting is stable on the M-matrices the recorder factors (`recorder.py`).

numba's cache of `recorder.py` does not see a change here (a cached function is keyed by its own file), so
`recorder.SPARSE_LU_SHA256` holds this file's hash and a test fails until it is updated: the edit to
`recorder.py` that updates it makes numba recompile the recorder.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _sort_range(a, lo, hi):
    """Insertion sort of a[lo:hi] (a column of L: short)."""
    for i in range(lo + 1, hi):
        key = a[i]
        j = i - 1
        while j >= lo and a[j] > key:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = key


@njit(cache=True, nogil=True)
def _append_unmarked(src, lo, hi, dst, top, mark, stamp):
    """Append the entries of src[lo:hi] not yet marked `stamp` to dst from `top` (marking them); the new top."""
    for e in range(lo, hi):
        i = src[e]
        if mark[i] != stamp:
            mark[i] = stamp
            dst[top] = i
            top += 1
    return top


@njit(cache=True, nogil=True)
def symbolic(ptr, idx):
    """The filled pattern (ptr, idx, diag) of the LU, without pivoting, of a matrix whose nonzeros are in
    the CSR pattern (ptr, idx) (an entry may be listed twice; the diagonal is added)."""
    n = ptr.size - 1
    # the symmetrised pattern, below the diagonal, by columns: column j holds i > j when (i, j) or (j, i)
    a_ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for e in range(ptr[i], ptr[i + 1]):
            j = idx[e]
            if j != i:
                a_ptr[min(i, j) + 1] += 1
    for j in range(n):
        a_ptr[j + 1] += a_ptr[j]
    a_idx = np.empty(a_ptr[n], dtype=np.int64)
    fill = a_ptr[:-1].copy()
    for i in range(n):
        for e in range(ptr[i], ptr[i + 1]):
            j = idx[e]
            if j != i:
                lo = min(i, j)
                a_idx[fill[lo]] = max(i, j)
                fill[lo] += 1
    # the columns of L: column j = its own entries ∪ its elimination-tree children's columns, minus j
    l_ptr = np.zeros(n + 1, dtype=np.int64)
    l_idx = np.empty(max(16, 4 * a_idx.size), dtype=np.int64)
    first_child = np.full(n, -1, dtype=np.int64)
    next_sibling = np.full(n, -1, dtype=np.int64)
    mark = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        top = l_ptr[j]
        if top + n - j > l_idx.size:
            grown = np.empty(max(2 * l_idx.size, top + n - j), dtype=np.int64)
            grown[:top] = l_idx[:top]
            l_idx = grown
        mark[j] = j
        top = _append_unmarked(a_idx, a_ptr[j], a_ptr[j + 1], l_idx, top, mark, j)
        c = first_child[j]
        while c >= 0:
            top = _append_unmarked(l_idx, l_ptr[c], l_ptr[c + 1], l_idx, top, mark, j)
            c = next_sibling[c]
        _sort_range(l_idx, l_ptr[j], top)
        l_ptr[j + 1] = top
        if top > l_ptr[j]:  # parent: the column's first entry below the diagonal
            p = l_idx[l_ptr[j]]
            next_sibling[j] = first_child[p]
            first_child[p] = j
    # the filled pattern by rows: row i = {j < i: i in column j of L} ∪ {i} ∪ column i of L
    count = np.ones(n, dtype=np.int64)
    for j in range(n):
        count[j] += l_ptr[j + 1] - l_ptr[j]
        for e in range(l_ptr[j], l_ptr[j + 1]):
            count[l_idx[e]] += 1
    f_ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        f_ptr[i + 1] = f_ptr[i] + count[i]
    f_idx = np.empty(f_ptr[n], dtype=np.int64)
    at = f_ptr[:-1].copy()
    diag = np.empty(n, dtype=np.int64)
    for j in range(n):  # by ascending j, so each row's left part comes out sorted
        diag[j] = at[j]
        f_idx[at[j]] = j
        at[j] += 1
        for e in range(l_ptr[j], l_ptr[j + 1]):
            i = l_idx[e]
            f_idx[at[j]] = i
            at[j] += 1
            f_idx[at[i]] = j
            at[i] += 1
    return f_ptr, f_idx, diag


@njit(cache=True, nogil=True)
def slot(ptr, idx, i, j):
    """Where entry (i, j) sits in the pattern (ptr, idx sorted within a row); -1 if it is not there."""
    lo, hi = ptr[i], ptr[i + 1]
    while lo < hi:
        mid = (lo + hi) // 2
        if idx[mid] < j:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < ptr[i + 1] and idx[lo] == j else -1


@njit(cache=True, nogil=True)
def lu_factor(ptr, idx, diag, vals):
    """LU of the matrix with values `vals` on the filled pattern, in place (row by row: each row is reduced
    by the rows above it that its left part names). False if a pivot is zero or not finite."""
    n = ptr.size - 1
    w = np.zeros(n)
    for i in range(n):
        for e in range(ptr[i], ptr[i + 1]):
            w[idx[e]] = vals[e]
        for e in range(ptr[i], diag[i]):
            c = idx[e]
            lic = w[c] / vals[diag[c]]
            w[c] = lic
            if lic != 0.0:
                for f in range(diag[c] + 1, ptr[c + 1]):
                    w[idx[f]] -= lic * vals[f]
        for e in range(ptr[i], ptr[i + 1]):
            vals[e] = w[idx[e]]
            w[idx[e]] = 0.0
        u = vals[diag[i]]
        if u == 0.0 or not np.isfinite(u):
            return False
    return True


@njit(cache=True, nogil=True)
def lu_solve(ptr, idx, diag, vals, b):
    """Solve LU x = b in place of b."""
    n = ptr.size - 1
    for i in range(n):
        t = b[i]
        for e in range(ptr[i], diag[i]):
            t -= vals[e] * b[idx[e]]
        b[i] = t
    for i in range(n - 1, -1, -1):
        t = b[i]
        for e in range(diag[i] + 1, ptr[i + 1]):
            t -= vals[e] * b[idx[e]]
        b[i] = t / vals[diag[i]]
    return b


@njit(cache=True, nogil=True)
def lu_solve_transposed(ptr, idx, diag, vals, b):
    """Solve (LU)ᵀ x = Uᵀ Lᵀ x = b in place of b."""
    n = ptr.size - 1
    for i in range(n):
        t = b[i] / vals[diag[i]]
        b[i] = t
        for e in range(diag[i] + 1, ptr[i + 1]):
            b[idx[e]] -= vals[e] * t
    for i in range(n - 1, -1, -1):
        t = b[i]
        for e in range(ptr[i], diag[i]):
            b[idx[e]] -= vals[e] * t
    return b


@njit(cache=True, nogil=True)
def lu_layout(ptr, idx, rank):
    """The filled pattern of the LU of Π (I − P_π) Πᵀ (state i at place rank[i]), and for each entry e of
    P_π's pattern the slot of its (rank[i], rank[j]) in that pattern."""
    n = ptr.size - 1
    m_ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        m_ptr[rank[i] + 1] = ptr[i + 1] - ptr[i]
    for i in range(n):
        m_ptr[i + 1] += m_ptr[i]
    m_idx = np.empty(idx.size, dtype=np.int64)
    for i in range(n):
        at = m_ptr[rank[i]]
        for e in range(ptr[i], ptr[i + 1]):
            m_idx[at + e - ptr[i]] = rank[idx[e]]
    f_ptr, f_idx, f_diag = symbolic(m_ptr, m_idx)
    of_p = np.empty(idx.size, dtype=np.int64)
    for i in range(n):
        for e in range(ptr[i], ptr[i + 1]):
            of_p[e] = slot(f_ptr, f_idx, rank[i], rank[idx[e]])
    return f_ptr, f_idx, f_diag, of_p


def fill_reducing_rank(ptr, idx) -> np.ndarray:
    """rank[i]: state i's place in a fill-reducing elimination order of I − P_π, computed once per MDP by
    SuperLU's minimum degree on the pattern of Bᵀ + B for the pattern that holds every policy's."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = ptr.size - 1
    if n <= 2:
        return np.arange(n)
    per_row = np.repeat(1.0 / np.diff(ptr), np.diff(ptr))  # a stochastic matrix on the pattern
    M = sp.eye(n, format="csr") - 0.5 * sp.csr_matrix((per_row, idx, ptr), shape=(n, n))  # nonsingular
    lu = spla.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu.perm_c.astype(np.int64)  # perm_c[i] is the column state i moves to
