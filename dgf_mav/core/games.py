"""2×2 bimatrix games and the two DGF game rounds.

The paper's Tables 2–5 are data here, not hard-coded answers: the solver enumerates pure Nash
equilibria of whatever payoffs it is given, so an operator can configure other payoffs and a
test can check games with zero or two equilibria.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BimatrixGame:
    """Row player's and column player's payoffs, ``row[i][j]`` for strategies (i, j)."""

    row: tuple[tuple[float, ...], ...]
    col: tuple[tuple[float, ...], ...]
    strategies: tuple[str, ...] = ("0", "1")

    @classmethod
    def from_pairs(cls, cells: Sequence[Sequence[tuple[float, float]]], strategies: Sequence[str]) -> "BimatrixGame":
        """Build from the ``(row payoff, column payoff)`` cells as printed in the paper."""
        row = tuple(tuple(float(c[0]) for c in line) for line in cells)
        col = tuple(tuple(float(c[1]) for c in line) for line in cells)
        return cls(row=row, col=col, strategies=tuple(strategies))

    def pure_nash(self) -> list[tuple[int, int]]:
        """All pure-strategy Nash equilibria (weak best responses on both sides)."""
        row = np.asarray(self.row)
        col = np.asarray(self.col)
        out = []
        for i in range(row.shape[0]):
            for j in range(row.shape[1]):
                if row[i, j] >= row[:, j].max() and col[i, j] >= col[i, :].max():
                    out.append((i, j))
        return out


# First-level game (hole assignment), strategies: fly to hole A, fly to hole B.
TABLE_2 = BimatrixGame.from_pairs([[(0, -2), (0, 0)], [(-2, -2), (-2, -1)]], ("A", "B"))  # i closer to A
TABLE_3 = BimatrixGame.from_pairs([[(-2, -1), (-2, -2)], [(0, 0), (0, -2)]], ("A", "B"))  # i closer to B
# Second-level game (passage order), strategies: pass, wait.
TABLE_4 = BimatrixGame.from_pairs([[(-2, -2), (1, 0)], [(-1, -1), (0, 0)]], ("pass", "wait"))  # i nearest
TABLE_5 = BimatrixGame.from_pairs([[(-2, -2), (-1, -1)], [(0, 1), (0, 0)]], ("pass", "wait"))  # j nearest


class GameError(ValueError):
    """A configured game has no usable pure equilibrium."""


def _unique_equilibrium(game: BimatrixGame) -> tuple[int, int]:
    eq = game.pure_nash()
    if not eq:
        raise GameError("game has no pure Nash equilibrium")
    # Several equilibria: prefer the one that sends the players different ways (the point of
    # both games is to split them), then the lexicographically first: deterministic.
    eq.sort(key=lambda e: (e[0] == e[1], e))
    return eq[0]


def assignment_round(
    d_first: np.ndarray,
    d_second: np.ndarray,
    *,
    closer_first: BimatrixGame = TABLE_2,
    closer_second: BimatrixGame = TABLE_3,
) -> np.ndarray:
    """First-level game for two holes: 0 = first hole, 1 = second, for each candidate UAV.

    Rounds pair the UAV relatively closest to the first hole's target (smallest
    ``d_first − d_second``) with the one relatively farthest, and each pair plays the table of
    who is closer. An odd UAV out is returned as -1 (the caller joins it to the smaller side).
    """
    n = len(d_first)
    out = np.full(n, -1, dtype=np.int16)
    order = np.argsort(d_first - d_second, kind="stable")
    lo, hi = 0, n - 1
    while lo < hi:
        i, j = order[lo], order[hi]  # i relatively closer to the first hole
        game = closer_first if (d_first[i] - d_second[i]) <= (d_first[j] - d_second[j]) else closer_second
        si, sj = _unique_equilibrium(game)
        out[i], out[j] = si, sj
        lo, hi = lo + 1, hi - 1
    return out


def passage_round(
    n_players: int, *, nearest_table: BimatrixGame = TABLE_4
) -> tuple[bool, bool]:
    """Second-level game between the UAV nearest the hole (row) and each other queued UAV.

    Returns ``(nearest passes, others pass)``. With the paper's Table 4 the nearest passes and
    every other waits; the game is played once per opponent but is the same game each time,
    so one solve answers all ``n_players - 1`` pairings.
    """
    if n_players <= 1:
        return True, False
    si, sj = _unique_equilibrium(nearest_table)
    return si == 0, sj == 0
