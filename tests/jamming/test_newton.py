"""Newton's helpers: the rattlers' moves out of their overlaps."""

import sys

import ensembles as E
import numpy as np
import pytest

import granresp
from granresp.core.contacts import find_contacts
from granresp.core.rattlers import find_rattlers
from granresp.jamming.state import EnthalpyState
from granresp.laws import make_law

newton_mod = sys.modules["granresp.jamming.newton"]


class _WholeSearch(newton_mod._Neighbourhood):
    """The reference: every pass searches the whole packing."""

    def build(self, add):
        self.core[add] = True
        self.sub = np.arange(len(self.state.radii))

    def contacts(self):
        st = self.state
        return find_contacts(st.x, st.radii, st.cell, st.law)


def _pushed_rattlers(seed):
    """A jammed packing whose rattlers are pushed into their nearest neighbour (overlap ~1e-3 <d>)."""
    pk = granresp.jam(1000, 1e-3, seed=seed)
    x = np.array(pk.positions)
    cell = np.diag(pk.box)
    radii = np.asarray(pk.radii)
    ratt = np.flatnonzero(pk.rattlers)
    assert len(ratt) >= 5
    for k in ratt:
        d = x - x[k]
        d -= np.round(d / np.diag(cell)) * np.diag(cell)
        r = np.sqrt((d**2).sum(axis=1))
        r[k] = np.inf
        m = int(np.argmin(r - radii))
        gap = r[m] - radii[m] - radii[k]
        x[k] += (gap + 2e-3 * radii.mean()) * d[m] / r[m]
    state = EnthalpyState(x=x, scale=1.0, cell0=cell, radii=radii, law=make_law("hertz"), pressure=1.0, fixed_box=True)
    return state, np.asarray(pk.rattlers)


def test_free_rattlers_searching_around_the_movers_moves_as_a_whole_search(monkeypatch, seed_set):
    for seed in E.seeds([0, 1], seed_set):
        state, rattler = _pushed_rattlers(seed)
        c0 = find_contacts(state.x, state.radii, state.cell, state.law)
        assert (rattler[c0.i] | rattler[c0.j]).sum() >= 5  # the pushes made overlaps to clear
        near = EnthalpyState(**{**state.__dict__, "x": state.x.copy()})
        c_near = newton_mod.free_rattlers(near, c0, rattler)
        with monkeypatch.context() as m:
            m.setattr(newton_mod, "_Neighbourhood", _WholeSearch)
            whole = EnthalpyState(**{**state.__dict__, "x": state.x.copy()})
            c_whole = newton_mod.free_rattlers(whole, c0, rattler)
        assert np.array_equal(near.x, whole.x)
        assert not np.array_equal(near.x, state.x)
        assert not (rattler[c_near.i] | rattler[c_near.j]).any()
        assert np.array_equal(c_near.i, c_whole.i) and np.array_equal(c_near.j, c_whole.j)
        # the rattlers found afresh are still those moved (non-rattlers never move)
        back = ~rattler
        assert np.array_equal(near.x[back], state.x[back])
        assert find_rattlers(c_near.i, c_near.j, c_near.n, len(state.radii))[rattler].all()


def test_newton_that_loses_ground_gives_back_the_state_it_was_given(seed_set):
    """A residual grown past ``give_up`` x its start ends Newton with the backbone it was given.

    With the factor 0 the rule fires at the second residual, after one step; the backbone must come
    back as it was (the caller's first-order stage goes on from where it stopped).
    """
    from granresp.core.cell import centred_images

    state, rattler = _pushed_rattlers(E.seeds([0], seed_set)[0])
    # and the backbone off balance
    state.x[~rattler] += (
        1e-7 * state.radii.mean() * np.random.default_rng(0).standard_normal((int((~rattler).sum()), 2))
    )
    start = centred_images(state.x, state.cell)
    info = newton_mod.newton(state, give_up=0.0)
    assert not info.converged and len(info.history) == 2  # one step taken, then given back
    # the backbone as given; the rattlers are moved out of their overlaps once more on the way out
    assert np.array_equal(state.x[~rattler], start[~rattler])
    # the same state polishes (the pushed rattlers freed, the backbone balanced)
    info = newton_mod.newton(state, give_up=newton_mod.NEWTON_GROWTH)
    assert info.converged and not np.array_equal(state.x, start)


def test_jam_balances_where_the_first_order_stage_stalled_and_newton_had_to_wander():
    """Harmonic N = 1000, p = 1e-5, seed 5: with the Python L-BFGS (before the compiled minimiser of
    issue 31) its first-order stage stalled at a residual of 7.7e-5 and only Newton's wandering (its
    residual first growing) reached the minimum; giving up there left it unbalanced.

    Regression for the validation run in which every Newton call gave up on growth (and this jam
    failed). The compiled minimiser sums in another order, and this jam no longer stalls: a control
    with Newton giving up on growth everywhere balances it too (as it does seeds 0-39 here, and the
    stalling jams found at N = 500-2000, p = 1e-5 and 1e-6: measured), so the control that failed is
    gone; Newton's giving up and wandering are tested on a state directly above.
    """
    pk = granresp.jam(1000, 1e-5, law="overlap", alpha=2.0, seed=5)
    assert pk.relative_residual <= max(1e-10, 5 * pk.balance_floor)


def test_a_rattler_caged_at_the_contact_floor_from_three_sides_is_relaxed():
    """A floor law's rattler whose neighbours overlap it at about the floor force (1e-14 eps).

    The neighbourhood of the rattler that stopped a jam (beta = 1.5, delta_ref = 2.5e-3, N = 1e3,
    seed 0), relative to it: counted with the floor, its contacts changed at every pass (one above
    the floor, then another) and the 2x2 steps jumped between them until the passes ran out
    (forces 1e-14 … 7e-14 eps); with every overlapping pair in its 2x2 problem it reaches its
    cage's balance point, or leaves the floor."""
    law = make_law("exponential", beta=1.5, delta_ref=2.5e-3)
    xs = [0.0, -0.2638443285352725, -0.9932496545794756, 0.7142913414410677, 0.17311152500776572]
    ys = [0.0, -1.1308580153033194, -0.3751059753111914, -0.7736615532341116, 1.0185775830572084]
    x = np.column_stack([xs + [1.0233696746733951], ys + [0.3097675102097224]])
    radii = np.array(
        [0.48438533473162687, 0.4745749549074877, 0.5779062809409179, 0.5688809406028649, 0.5491185065684314]
        + [0.5601493507722591]
    )
    x = x + 5.0
    state = EnthalpyState(x=x.copy(), scale=1.0, cell0=10.0 * np.eye(2), radii=radii, law=law, pressure=0.0)
    c = find_contacts(state.x, state.radii, state.cell, law)
    held = (c.i == 0) | (c.j == 0)
    assert held.any() and np.all(c.f[held] < 1e-9)  # caged near the floor
    rattler = np.zeros(6, bool)
    rattler[0] = True
    c = newton_mod.free_rattlers(state, c, rattler)
    assert np.all(state.x[1:] == x[1:])  # its cage is held
    every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
    on = (every.i == 0) | (every.j == 0)
    sign = np.where(every.j[on] == 0, 1.0, -1.0)  # the force on j is +f n
    net = (sign * every.f[on])[:, None] * every.n[on]
    left = c.select((c.i == 0) | (c.j == 0))
    assert len(left) == 0 or np.hypot(*net.sum(axis=0)) <= law.contact_floor, (len(left), net)


def test_a_floor_laws_rattler_pinched_in_a_balanced_cage_is_slid_out():
    """A rattler held between two opposite neighbours at 10x the floor force, balanced, with a weak
    pair below the floor at right angles that gives its 2x2 K a sideways stiffness of ~1% of its
    trace (the case of the soak's jam(60, 0.1, law='exponential', box='shear', seed=1876, beta=3.0,
    delta_ref=0.0358): forces 1.0e-11 eps on both sides, 180.2 deg apart). Balanced, it used to be
    handed back carrying the force; sideways, both overlaps relax, and it must leave the floor."""
    law = make_law("exponential", beta=3.0, delta_ref=0.0358)
    d_main = 1.0 - law.overlap_at_force(10.0 * law.contact_floor, 0.5, 0.5)
    d_weak = 1.0 - law.overlap_at_force(0.1 * law.contact_floor, 0.5, 0.5)
    x = np.array([[5.0, 5.0], [5.0 - d_main, 5.0], [5.0 + d_main, 5.0], [5.0, 5.0 + d_weak]])
    state = EnthalpyState(x=x.copy(), scale=1.0, cell0=20.0 * np.eye(2), radii=np.full(4, 0.5), law=law, pressure=0.0)
    c = find_contacts(state.x, state.radii, state.cell, law)
    assert len(c) == 2 and np.allclose(c.f, 10.0 * law.contact_floor)
    every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
    assert len(every) == 3  # the weak pair: below the floor, but in the 2x2 problem
    rattler = np.array([True, False, False, False])
    c = newton_mod.free_rattlers(state, c, rattler)
    assert np.all(state.x[1:] == x[1:])  # its cage is held
    assert len(c.select((c.i == 0) | (c.j == 0))) == 0  # no contact above the floor left


def test_two_pinched_floor_law_rattlers_in_contact_are_not_slid_into_each_other():
    """The soak's jam(352, 0.1, law='exponential', box='shear', seed=572, beta=2.0, delta_ref=0.009443):
    two pinched rattlers touching each other were slid sideways together, each move judged beside the
    other's trial; one was taken back and the other's kept, overlapping it at 2.7e30 eps, so the
    rattlers never freed and the jam failed to balance (residual 1.5e-5). Now balanced, its rattlers
    free."""
    pk = granresp.jam(352, 0.1, law="exponential", box="shear", seed=572, beta=2.0, delta_ref=0.009443)
    assert pk.relative_residual <= max(1e-10, 5.0 * pk.balance_floor)
    c, r = pk.contacts, pk.rattlers
    on = r[c.i] | r[c.j]
    assert not on.any() or c.f[on].max() <= 1e-10 * float(pk.backbone.f.mean())


def test_a_floor_laws_rattler_whose_pairs_are_far_below_the_floor_takes_a_finite_step():
    """Stiffnesses near the underflow made a rattler's 2x2 determinant 0 and its step 0/0: NaN centres
    (that crashed a worker in the compiled cell list). Two rattlers, one with a contact just above the
    floor (so the passes run), one held only by a pair at 1e-170 eps."""
    law = make_law("exponential", beta=2.0, delta_ref=0.01)
    gap = [1.0 - law.overlap_at_force(f, 0.5, 0.5) for f in (1e3 * law.contact_floor, 1e-170)]
    x = np.array([[5.0, 5.0], [5.0 + gap[0], 5.0], [12.0, 12.0], [12.0, 12.0 + gap[1]]])
    state = EnthalpyState(x=x.copy(), scale=1.0, cell0=20.0 * np.eye(2), radii=np.full(4, 0.5), law=law, pressure=0.0)
    c = find_contacts(state.x, state.radii, state.cell, law)
    assert len(c) == 1  # the 1e-170 pair is no contact
    every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
    assert len(every) == 2 and 0.0 < every.k.min() < 1e-160
    c = newton_mod.free_rattlers(state, c, np.array([True, False, True, False]))
    assert np.all(np.isfinite(state.x)) and len(c) == 0


def test_the_neighbour_search_refuses_a_non_finite_centre():
    from granresp.core.cell import neighbour_pairs

    x = np.array([[1.0, 1.0], [np.nan, 2.0], [3.0, 3.0]])
    with pytest.raises(ValueError, match=r"non-finite particle position: particle 1"):
        neighbour_pairs(x, 10.0 * np.eye(2), 1.0)
