"""The bimatrix solver on the paper's tables and on games with zero or two equilibria."""
import numpy as np
import pytest

from dgf_mav.core.games import (
    TABLE_2,
    TABLE_3,
    TABLE_4,
    TABLE_5,
    BimatrixGame,
    GameError,
    assignment_round,
    passage_round,
)


def test_paper_tables_have_the_papers_equilibria():
    assert TABLE_2.pure_nash() == [(0, 1)]  # i (closer to A) to A, j to B
    assert TABLE_3.pure_nash() == [(1, 0)]  # i (closer to B) to B, j to A
    assert TABLE_4.pure_nash() == [(0, 1)]  # nearest passes, the other waits
    assert TABLE_5.pure_nash() == [(1, 0)]  # j nearest: j passes, i waits


def test_matching_pennies_has_no_pure_equilibrium():
    pennies = BimatrixGame.from_pairs([[(1, -1), (-1, 1)], [(-1, 1), (1, -1)]], ("H", "T"))
    assert pennies.pure_nash() == []
    with pytest.raises(GameError):
        assignment_round(np.array([1.0, 5.0]), np.array([5.0, 1.0]), closer_first=pennies)


def test_coordination_game_has_two_equilibria():
    coord = BimatrixGame.from_pairs([[(2, 2), (0, 0)], [(0, 0), (1, 1)]], ("x", "y"))
    assert coord.pure_nash() == [(0, 0), (1, 1)]


def test_two_equilibria_prefers_the_splitting_one():
    both = BimatrixGame.from_pairs([[(1, 1), (1, 1)], [(1, 1), (0, 0)]], ("A", "B"))
    assert set(both.pure_nash()) == {(0, 0), (0, 1), (1, 0)}
    side = assignment_round(np.array([1.0, 9.0]), np.array([9.0, 1.0]), closer_first=both, closer_second=both)
    assert sorted(side.tolist()) == [0, 1]


def test_assignment_round_balances_and_sends_each_to_its_relative_side():
    rng = np.random.default_rng(0)
    d_a = rng.uniform(10, 50, 9)
    d_b = rng.uniform(10, 50, 9)
    side = assignment_round(d_a, d_b)
    assert np.count_nonzero(side == 0) == 4 and np.count_nonzero(side == 1) == 4
    assert np.count_nonzero(side == -1) == 1  # the odd one out is left to the caller
    diff = d_a - d_b
    assert diff[side == 0].max() <= diff[side == 1].min()


def test_configured_payoffs_change_the_answer():
    # Swap the tables: the UAV closer to A is now sent to B.
    side = assignment_round(np.array([1.0, 9.0]), np.array([9.0, 1.0]), closer_first=TABLE_3, closer_second=TABLE_2)
    assert side.tolist() == [1, 0]


def test_passage_round():
    assert passage_round(3) == (True, False)
    assert passage_round(1) == (True, False)
    assert passage_round(3, nearest_table=TABLE_5) == (False, True)
