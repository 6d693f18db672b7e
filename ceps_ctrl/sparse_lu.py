"""Symbolic sparse LU of a CasADi SX matrix, for small stiff systems.

The Rosenbrock steps solve several systems with the same matrix
``W = I/(gamma h) - J``. CasADi's SX ``solve`` writes a dense QR per call; here the
matrix is factored once, ``P W P^T = L U`` on its sparsity pattern in a
minimum-degree order, and each right-hand side costs one forward and one back
substitution. No pivoting: ``W`` is dominated by ``I/(gamma h)`` on the diagonal
at the step sizes used, and the elimination order keeps the Schur complements of
the mechanical (mass-spring-damper) blocks positive; a test checks the solve
against LAPACK at states across the operating range.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


def min_degree_order(rows: list[set[int]]) -> list[int]:
    """Greedy minimum-degree elimination order of a symmetric pattern (adjacency sets)."""
    adj = [set(r) for r in rows]
    n = len(adj)
    for i in range(n):
        adj[i].discard(i)
    alive = set(range(n))
    order: list[int] = []
    while alive:
        k = min(alive, key=lambda i: (len(adj[i] & alive), i))
        nb = adj[k] & alive
        for a in nb:
            adj[a] |= nb - {a}
        alive.remove(k)
        order.append(k)
    return order


@dataclass
class SymbolicLU:
    """Factors of ``W[perm][:, perm] = L U`` as sparse dicts of SX entries."""

    n: int
    perm: list[int]
    L: list[dict[int, ca.SX]]  # row i: {j: L_ij} for j < i (unit diagonal implied)
    U: list[dict[int, ca.SX]]  # row i: {j: U_ij} for j >= i

    def solve(self, b: ca.SX) -> ca.SX:
        """``W^{-1} b`` by forward and back substitution."""
        n = self.n
        y: list[ca.SX] = [None] * n  # type: ignore[list-item]
        for i in range(n):
            acc = b[self.perm[i]]
            for j, lij in self.L[i].items():
                acc = acc - lij * y[j]
            y[i] = acc
        z: list[ca.SX] = [None] * n  # type: ignore[list-item]
        for i in range(n - 1, -1, -1):
            acc = y[i]
            for j, uij in self.U[i].items():
                if j != i:
                    acc = acc - uij * z[j]
            z[i] = acc / self.U[i][i]
        out = [None] * n
        for i in range(n):
            out[self.perm[i]] = z[i]
        return ca.vertcat(*out)


def factor(W: ca.SX) -> SymbolicLU:
    """Factor a square SX matrix without pivoting, in minimum-degree order."""
    n = W.size1()
    if W.size2() != n:
        raise ValueError("factor needs a square matrix")
    sp = W.sparsity()
    rows: list[set[int]] = [set() for _ in range(n)]
    entries: dict[tuple[int, int], ca.SX] = {}
    for r, c in zip(sp.get_triplet()[0], sp.get_triplet()[1], strict=True):
        rows[r].add(c)
        rows[c].add(r)
        entries[(r, c)] = W[r, c]
    for i in range(n):
        rows[i].add(i)
    perm = min_degree_order(rows)
    pos = {old: new for new, old in enumerate(perm)}
    A: list[dict[int, ca.SX]] = [dict() for _ in range(n)]
    for (r, c), v in entries.items():
        A[pos[r]][pos[c]] = v
    for i in range(n):
        if i not in A[i]:
            raise ValueError(f"structural zero on the diagonal at row {perm[i]}")
    L: list[dict[int, ca.SX]] = [dict() for _ in range(n)]
    # right-looking elimination on row dicts
    for k in range(n):
        piv = A[k][k]
        for i in range(k + 1, n):
            if k not in A[i]:
                continue
            lik = A[i].pop(k) / piv
            L[i][k] = lik
            for j, ukj in A[k].items():
                if j > k:
                    A[i][j] = A[i].get(j, 0) - lik * ukj
    U = [{j: v for j, v in A[i].items() if j >= i} for i in range(n)]
    return SymbolicLU(n, perm, L, U)
