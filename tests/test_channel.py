"""The channel search's quadtree: its adjacency against a brute-force one, and the points where leaves meet.

The brute force works in whole cells of the finest level, so touching is exact.
"""

import math

import numpy as np

from arm_nav_baselines import channel
from arm_nav_baselines.proof import BASE_CELLS, children_of

LEVELS = 3
LOW2 = 0.05


def random_quadtree(rng):
    """Sorted keys per level of a quadtree over the base cells, random leaves split twice."""
    base1, base2 = BASE_CELLS
    keys = [np.arange(base1 * base2, dtype=np.int64)]
    for level in range(1, LEVELS):
        parents = keys[level - 1]
        split = rng.random(len(parents)) < (0.3 if level == 1 else 0.5)
        split[: base2 * 2] |= level == 1  # split along θ1 = 0 too, to cross the wrap
        keys[level - 1] = parents[~split]
        keys.append(children_of(parents[split], base2 << (level - 1)))
    return keys


def flattened(keys):
    sizes = [len(k) for k in keys]
    first = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
    return np.concatenate(keys), first, np.repeat(np.arange(len(keys), dtype=np.int64), sizes)


def test_adjacency_is_every_touching_pair_and_nothing_else():
    rng = np.random.default_rng(0)
    leaves, first, leaf_level = flattened(random_quadtree(rng))
    base1, base2 = BASE_CELLS
    offsets, neighbours = channel._adjacency(leaves, first, leaf_level, base1, base2)
    found = {(a, int(b)) for a in range(len(leaves)) for b in neighbours[offsets[a] : offsets[a + 1]]}
    # Boxes in finest cells: [i0, i1] × [j0, j1], θ1 periodic over n1 finest cells.
    scale = 1 << (LEVELS - 1 - leaf_level)
    n2_own = base2 << leaf_level
    i0, j0 = leaves // n2_own * scale, leaves % n2_own * scale
    i1, j1 = i0 + scale, j0 + scale
    n1 = base1 << (LEVELS - 1)
    meets2 = (j0[:, None] <= j1[None, :]) & (j0[None, :] <= j1[:, None])
    meets1 = np.zeros_like(meets2)
    for shift in (-n1, 0, n1):
        meets1 |= (i0[:, None] <= i1[None, :] + shift) & (i0[None, :] + shift <= i1[:, None])
    touching = meets1 & meets2
    np.fill_diagonal(touching, False)
    expected = {(int(a), int(b)) for a, b in zip(*np.nonzero(touching), strict=True)}
    assert found == expected
    assert len(expected) > 10_000
    # Pairs across θ1 = 0 are among them.
    assert any(i0[a] == 0 and i1[b] == n1 for a, b in expected)


def test_the_point_where_two_leaves_meet_lies_in_both():
    rng = np.random.default_rng(1)
    leaves, first, leaf_level = flattened(random_quadtree(rng))
    base1, base2 = BASE_CELLS
    offsets, neighbours = channel._adjacency(leaves, first, leaf_level, base1, base2)
    checked = 0
    for a in rng.choice(len(leaves), 400, replace=False):
        box_a = channel._box(leaves, leaf_level, a, base1, base2, LOW2)
        for b in neighbours[offsets[a] : offsets[a + 1]]:
            box_b = channel._box(leaves, leaf_level, b, base1, base2, LOW2)
            theta1, theta2 = channel._portal(box_a, box_b)
            assert box_a[0] - 1e-12 <= theta1 <= box_a[1] + 1e-12
            assert box_a[2] - 1e-12 <= theta2 <= box_a[3] + 1e-12
            assert any(
                box_b[0] - 1e-12 <= theta1 + shift <= box_b[1] + 1e-12
                for shift in (-2 * math.pi, 0, 2 * math.pi)
            )
            assert box_b[2] - 1e-12 <= theta2 <= box_b[3] + 1e-12
            checked += 1
    assert checked > 2000
