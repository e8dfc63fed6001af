"""The slots the UAVs through their last wall gather on (dgf_mav.core.gathering)."""
from __future__ import annotations

import numpy as np
import pytest

from dgf_mav.core.gathering import slot_offsets


@pytest.mark.parametrize("count", [1, 2, 4, 7, 14, 25, 50])
def test_every_slot_is_a_lattice_spacing_from_every_other(count: int) -> None:
    off = slot_offsets(np.arange(count), np.full(count, count), 5.0)
    if count > 1:
        d = np.linalg.norm(off[:, None] - off[None], axis=2)
        np.fill_diagonal(d, np.inf)
        assert d.min() == pytest.approx(5.0)  # a hex lattice: neighbours d apart, none nearer
    assert np.allclose(off.mean(axis=0)[0], 0.0, atol=2.5)  # centred along the wall


def test_the_first_through_takes_the_back_row_so_later_ones_never_cross_it() -> None:
    off = slot_offsets(np.arange(12), np.full(12, 12), 5.0)
    away = off[:, 1]
    assert away[0] == away.max()  # rank 0 is in the row farthest from the wall
    assert np.all(np.diff(away) <= 1e-9)  # later ranks never farther back than earlier ones


def test_a_block_near_the_wall_moves_back_to_keep_the_exit_free() -> None:
    # Target 8 m behind the wall, 25 UAVs: the front row would sit nearer than 13 m.
    off = slot_offsets(np.arange(25), np.full(25, 25), 5.0, depth=8.0, keep=13.0)
    front = 8.0 + off[:, 1].min()
    assert front >= 13.0 - 1e-9
    far = slot_offsets(np.arange(25), np.full(25, 25), 5.0, depth=60.0, keep=13.0)
    assert np.allclose(far, slot_offsets(np.arange(25), np.full(25, 25), 5.0))  # far enough: unchanged
