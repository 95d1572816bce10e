"""Neighbour search against scipy's k-d tree, with and without periodicity."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphkit.api.errors import ConfigError
from sphkit.api.particles import ParticleSet
from sphkit.sph.neighbors import NeighborList


def particle_set(pos):
    n = len(pos)
    return ParticleSet(pos, np.zeros(n), np.zeros(n), np.ones(n), np.ones(n))


def pair_set(nl, ps):
    ids = ps.id
    out = set()
    for i in range(len(ps)):
        for j in nl.index[nl.start[i]:nl.start[i + 1]]:
            out.add((int(ids[i]), int(ids[j])))
    return out


def reference_pairs(pos, rc, boxsize=None):
    tree = cKDTree(pos, boxsize=boxsize)
    pairs = tree.query_pairs(rc)
    return {(i, j) for i, j in pairs} | {(j, i) for i, j in pairs}


@pytest.mark.parametrize("periodic", [(None, None), ((0.0, 1.0), None), (None, (0.0, 1.0)),
                                      ((0.0, 1.0), (0.0, 1.0))])
def test_pairs_match_kdtree(periodic):
    """The same pairs as a k-d tree, each listed once (the count is checked as well as the
    set), with either axis or both periodic."""
    rng = np.random.default_rng(1)
    pos = rng.random((3000, 2))
    ps = particle_set(pos.copy())
    nl = NeighborList(0.05, 0.01, periodic)
    nl.build(ps)
    box = None
    if periodic != (None, None):
        box = [1.0 if p is not None else 1e6 for p in periodic]
    ref = reference_pairs(pos, 0.06, box)
    assert pair_set(nl, ps) == ref
    assert nl.pair_count == len(ref)


def test_build_sorts_particles_in_place_and_keeps_ids():
    rng = np.random.default_rng(2)
    pos = rng.random((500, 2))
    ps = particle_set(pos.copy())
    arr = ps.pos
    NeighborList(0.1, 0.0).build(ps)
    assert ps.pos is arr  # references stay valid
    np.testing.assert_array_equal(ps.in_id_order("pos"), pos)


def test_rebuild_only_after_half_skin():
    rng = np.random.default_rng(3)
    ps = particle_set(rng.random((400, 2)))
    nl = NeighborList(0.05, 0.02)
    nl.build(ps)
    ps.pos[0, 0] += 0.009
    assert not nl.update(ps)
    ps.pos[0, 0] += 0.002
    assert nl.update(ps)


def test_periodic_domain_too_small_is_a_config_error():
    with pytest.raises(ConfigError, match="shorter than three neighbour cut-offs"):
        NeighborList(0.2, 0.05, ((0.0, 0.5), None))


def test_wrap_moves_positions_into_the_period():
    nl = NeighborList(0.05, 0.0, ((0.0, 1.0), None))
    pos = np.array([[1.2, 3.0], [-0.1, 0.0]])
    nl.wrap(pos)
    np.testing.assert_allclose(pos, [[0.2, 3.0], [0.9, 0.0]])


def test_later_builds_list_the_same_pairs_in_one_pass_or_two():
    """From the second build on, pairs are listed in one pass into per-particle slots sized
    by the last build; a particle that outgrows its slots (here: the particles squeezed into
    a quarter of the box, four times the neighbours) falls back to counting first. Both
    paths give the k-d tree's pairs, each once."""
    rng = np.random.default_rng(4)
    pos = rng.random((2000, 2))
    ps = particle_set(pos.copy())
    nl = NeighborList(0.05, 0.01, ((0.0, 1.0), None))
    nl.build(ps)
    for moved in (np.clip(pos + 0.003 * rng.standard_normal(pos.shape), 0.0, 0.999), 0.5 * pos):
        moved[:, 0] %= 1.0
        ps.pos[:] = moved[ps.id]  # rows are in cell order; row r holds particle id[r]
        nl.build(ps)
        ref = reference_pairs(moved, 0.06, [1.0, 1e6])
        assert pair_set(nl, ps) == ref
        assert nl.pair_count == len(ref)


@pytest.mark.parametrize("moved", [0, 6, 300])
def test_reorder_permutes_every_field(moved):
    """ParticleSet.reorder gives new[i] = old[perm[i]] for every field (vector, scalar,
    boolean and integer), whether no row, a few rows or most rows move; the arrays stay the
    same objects (references held by stages remain valid)."""
    rng = np.random.default_rng(5)
    n = 400
    ps = particle_set(rng.random((n, 2)))
    extra = ps.add_field("extra", (2,))
    extra[:] = rng.random((n, 2))
    ps.add_field("flag", dtype=np.bool_)[:] = rng.random(n) < 0.5
    perm = np.arange(n)
    rows = rng.choice(n, size=moved, replace=False)
    perm[rows] = rows[rng.permutation(moved)]
    before = {k: v.copy() for k, v in ps.fields.items()}
    objects = {k: v for k, v in ps.fields.items()}
    ps.reorder(perm)
    for k, v in ps.fields.items():
        assert v is objects[k]
        np.testing.assert_array_equal(v, before[k][perm], err_msg=k)


def test_particles_are_sorted_only_every_reorder_every_builds():
    """With reorder_every = 3 the rows are sorted into cell order at builds 1 and 4 only;
    the builds between find the same pairs as a k-d tree through a sorted index."""
    rng = np.random.default_rng(6)
    pos = rng.random((1500, 2))
    ps = particle_set(pos.copy())
    nl = NeighborList(0.05, 0.01, reorder_every=3)
    versions = []
    for build in range(5):
        moved = np.clip(pos + 0.02 * build * rng.standard_normal(pos.shape), 0.0, 1.0)
        ps.pos[:] = moved[ps.id]
        nl.build(ps)
        versions.append(ps.version)
        assert pair_set(nl, ps) == reference_pairs(moved, 0.06)
    assert np.diff(versions).tolist() == [0, 0, 1, 0]
    with pytest.raises(ConfigError, match="reorder_every = 0"):
        NeighborList(0.05, 0.01, reorder_every=0)


def _within(nl, ps, rc):
    """The listed pairs (by id) closer than rc."""
    pos = ps.pos
    out = set()
    for i in range(len(ps)):
        for j in nl.index[nl.start[i]:nl.start[i + 1]]:
            if np.sum((pos[i] - pos[j]) ** 2) < rc * rc:
                out.add((int(ps.id[i]), int(ps.id[j])))
    return out


def _by_id(ps, pairs):
    return {(int(ps.id[i]), int(ps.id[j])) for i, j in pairs}


@pytest.mark.parametrize("skin", [0.0, 0.005, 0.02, 0.05])
def test_pairs_within_the_support_do_not_depend_on_the_skin(skin):
    """Random motions over many updates: with any skin the listed pairs closer than the
    support are exactly the k-d tree's at the current positions (the Verlet list is exact),
    so the skin and the rebuild rule change which pairs are listed, never which interact."""
    rng = np.random.default_rng(7)
    cutoff = 0.03
    pos = rng.random((2000, 2))
    ps = particle_set(pos.copy())
    nl = NeighborList(cutoff, skin)
    nl.build(ps)
    vel = rng.normal(0.0, 1.0, (2000, 2)) * (rng.random((2000, 1)) < 0.1)  # 10 % move
    for _ in range(25):
        ps.pos[:] += 2e-3 * vel[ps.id]  # rows are reordered at builds; ids are not
        nl.update(ps)
        ref = _by_id(ps, reference_pairs(ps.pos, cutoff))
        assert _within(nl, ps, cutoff) == ref
    assert nl.builds >= 2  # the motion outgrew every skin at least once

