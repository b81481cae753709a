"""Conjugation rules: eligibility, entry exclusion, pilus lifetime, roles and partners."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conjugation_env.sim import DONOR, RECIPIENT, TRANSCONJUGANT

from .helpers import make_sim, row_of

GAP = 9.6  # centre spacing of two parallel rods of half-width 5: they touch (0.4 overlap)
ADULT = (2, 3)  # elongation 5 > cell_infancy*length = 3 (defaults)


def _conj_sim(seed: int = 0, effects=("conjugation",), **params):
    params.setdefault("c_time", 5)
    return make_sim(effects, width=1000, height=1000, seed=seed, parameters=params)


def _stack(sim, x, y, roles, elongations=None):
    """Parallel horizontal rods stacked along y, each touching the next."""
    elongations = elongations or [ADULT] * len(roles)
    return [sim.add_cell(x, y + k * GAP, 0.0, r, elongation=e)
            for k, (r, e) in enumerate(zip(roles, elongations, strict=True))]


def _run_checked(sim, n):
    for _ in range(n):
        sim.step()
        sim.check_invariants()  # pili join living, conjugating cells only


def _col(sim, name, cid):
    return getattr(sim.cells, name)[row_of(sim, cid)]


def test_donor_converts_touching_recipient():
    sim = _conj_sim(p_d=1.0)
    d, r = _stack(sim, 500, 500, [DONOR, RECIPIENT])
    _run_checked(sim, 3)
    assert sim.conjugations == 1
    assert _col(sim, "role", r) == TRANSCONJUGANT
    assert _col(sim, "plasmid", r)
    assert _col(sim, "partner", r) == DONOR
    assert _col(sim, "role", d) == DONOR and _col(sim, "partner", d) == -1


def test_entry_exclusion_no_pilus_to_a_plasmid_carrier():
    sim = _conj_sim(p_d=1.0, p_t1=1.0, p_t2=1.0)
    _stack(sim, 300, 300, [DONOR, DONOR])
    _stack(sim, 600, 600, [DONOR, TRANSCONJUGANT, DONOR])
    _run_checked(sim, 40)
    assert sim.conjugations == 0
    assert len(sim.world.space.constraints) == 0
    assert not sim.cells.conjugating.any()


def test_a_recipient_is_converted_only_once():
    sim = _conj_sim(p_d=1.0, p_t1=1.0, p_t2=1.0, c_time=3)
    _stack(sim, 500, 500, [DONOR, RECIPIENT])
    _run_checked(sim, 60)
    assert sim.conjugations == 1          # afterwards the mate carries the plasmid
    assert not sim.cells.conjugating.any()
    assert len(sim.world.space.constraints) == 0


@pytest.mark.parametrize("infancy, young, adult", [(0.2, 3, 4), (0.5, 7, 8), (0.0, 0, 1)])
def test_infant_donors_never_start_a_pilus(infancy, young, adult):
    sim = _conj_sim(p_d=1.0, cell_infancy=infancy)
    length = sim.params.length
    assert young <= infancy * length < adult
    pairs = [_stack(sim, 100 + 80 * k, 100, [DONOR, RECIPIENT], [(0, e), (0, 0)])
             for k, e in enumerate(range(young + 1))]
    _run_checked(sim, 30)
    assert sim.conjugations == 0
    assert all(_col(sim, "role", r) == RECIPIENT for _, r in pairs)
    # the same setup one unit older conjugates at once
    sim = _conj_sim(p_d=1.0, cell_infancy=infancy)
    _, r = _stack(sim, 100, 100, [DONOR, RECIPIENT], [(adult, 0), (0, 0)])
    _run_checked(sim, 2)
    assert sim.conjugations == 1 and _col(sim, "role", r) == TRANSCONJUGANT


def test_infancy_ends_as_the_donor_grows():
    sim = _conj_sim(p_d=1.0, effects=("conjugation", "growth"), growth_speed=2,
                    max_overlap=10)
    d, r = _stack(sim, 500, 500, [DONOR, RECIPIENT], [(0, 0), (0, 0)])
    threshold = sim.params.cell_infancy * sim.params.length
    while sim.conjugations == 0:
        assert sim.iteration < 40
        before = int(_col(sim, "elongation", d))
        sim.step()
    # the first pilus starts in the very iteration whose elongation tick takes the donor
    # past infancy (elongation comes before conjugation in an iteration)
    assert before <= threshold < _col(sim, "elongation", d)
    assert _col(sim, "role", r) == TRANSCONJUGANT


@pytest.mark.parametrize("c_time", [1, 4, 11])
def test_pilus_lasts_exactly_c_time_iterations(c_time):
    sim = _conj_sim(p_d=1.0, c_time=c_time)
    d, r = _stack(sim, 500, 500, [DONOR, RECIPIENT])
    flags, springs = [], []
    for _ in range(c_time + 8):
        sim.step()
        sim.check_invariants()
        flags.append((bool(_col(sim, "conjugating", d)), bool(_col(sim, "conjugating", r))))
        springs.append(len(sim.world.space.constraints))
    assert all(a == b for a, b in flags)  # both cells conjugate together
    on = [a for a, _ in flags]
    # no contacts before the first physics step: the pilus starts in iteration 1
    assert on == [False] + [True] * c_time + [False] * 7
    assert springs == [int(x) for x in on]
    assert sim.spring_remaining.size == 0


def test_pilus_is_a_damped_spring_between_the_centres():
    sim = _conj_sim(p_d=1.0, c_time=50, spring_rest_length=7.0, spring_stiffness=3.0,
                    spring_damping=2.0)
    _stack(sim, 500, 500, [DONOR, RECIPIENT])
    sim.run(2)
    (spring,) = sim.world.space.constraints
    assert spring.rest_length == 7.0 and spring.stiffness == 3.0 and spring.damping == 2.0
    assert tuple(spring.anchor_a) == (0.0, 0.0) and tuple(spring.anchor_b) == (0.0, 0.0)
    assert {spring.a, spring.b} == set(sim.world.bodies)


def test_mate_of_transconjugant_gets_partner_transconjugant():
    sim = _conj_sim(p_d=1.0, p_t1=1.0, p_t2=1.0, c_time=3)
    d, a, b = _stack(sim, 500, 500, [DONOR, RECIPIENT, RECIPIENT])
    _run_checked(sim, 40)
    assert sim.conjugations == 2
    assert (_col(sim, "role", a), _col(sim, "partner", a)) == (TRANSCONJUGANT, DONOR)
    assert (_col(sim, "role", b), _col(sim, "partner", b)) == (TRANSCONJUGANT, TRANSCONJUGANT)


@pytest.mark.parametrize("p_t1, p_t2, converted", [
    (1.0, 0.0, "from_t1"), (0.0, 1.0, "from_t2"), (0.0, 0.0, "none"), (1.0, 1.0, "both")])
def test_p_t1_applies_to_partner_donor_and_p_t2_to_partner_transconjugant(p_t1, p_t2,
                                                                           converted):
    sim = _conj_sim(p_d=0.0, p_t1=p_t1, p_t2=p_t2)
    t1, r1 = _stack(sim, 200, 200, [TRANSCONJUGANT, RECIPIENT])
    t2, r2 = _stack(sim, 700, 700, [TRANSCONJUGANT, RECIPIENT])
    sim.cells.partner[row_of(sim, t2)] = TRANSCONJUGANT
    # and a donor whose trials never succeed (p_d = 0)
    _, r3 = _stack(sim, 200, 700, [DONOR, RECIPIENT])
    _run_checked(sim, 30)
    got1 = bool(_col(sim, "role", r1) == TRANSCONJUGANT)
    got2 = bool(_col(sim, "role", r2) == TRANSCONJUGANT)
    assert (got1, got2) == {"from_t1": (True, False), "from_t2": (False, True),
                            "none": (False, False), "both": (True, True)}[converted]
    assert _col(sim, "role", r3) == RECIPIENT
    if got1:
        assert _col(sim, "partner", r1) == TRANSCONJUGANT
    assert sim.conjugations == int(got1) + int(got2)


def test_transconjugants_do_not_donate_when_disabled():
    sim = _conj_sim(p_d=1.0, p_t1=1.0, p_t2=1.0, transconjugants_donate=False, c_time=3)
    d, a, b = _stack(sim, 500, 500, [DONOR, RECIPIENT, RECIPIENT])
    t, r = _stack(sim, 200, 200, [TRANSCONJUGANT, RECIPIENT])
    _run_checked(sim, 40)
    assert _col(sim, "role", a) == TRANSCONJUGANT     # donors still donate
    assert _col(sim, "role", b) == RECIPIENT          # the new transconjugant does not
    assert _col(sim, "role", r) == RECIPIENT          # nor an initial one
    assert sim.conjugations == 1


def test_mate_is_chosen_among_touching_cells_at_random():
    mates = set()
    for seed in range(12):
        sim = _conj_sim(seed=seed, p_d=1.0)
        below, d, above = _stack(sim, 500, 500, [RECIPIENT, DONOR, RECIPIENT])
        far = sim.add_cell(800, 800, 0.0, RECIPIENT)
        sim.run(2)
        assert sim.conjugations == 1
        assert _col(sim, "role", far) == RECIPIENT
        mates.add(below if _col(sim, "role", below) == TRANSCONJUGANT else above)
    assert mates == {below, above}


def test_trial_is_bernoulli_with_probability_p_d():
    p_d, k, pairs = 0.1, 5, 200
    sim = _conj_sim(seed=1, p_d=p_d, c_time=100)
    for j in range(pairs):
        _stack(sim, 40 + 60 * (j % 15), 40 + 30 * (j // 15), [DONOR, RECIPIENT])
    sim.step()  # contacts exist from now on
    assert sim.conjugations == 0
    sim.run(k)
    expected = 1 - (1 - p_d) ** k
    sd = math.sqrt(expected * (1 - expected) / pairs)
    assert abs(sim.conjugations / pairs - expected) < 4 * sd
    assert np.count_nonzero(sim.cells.role == TRANSCONJUGANT) == sim.conjugations


def test_mates_are_the_same_for_few_and_many_successful_trials():
    """Mate lists agree whichever way they are gathered (few or many successes)."""
    from conjugation_env.sim import Simulator, load_scene

    scene = load_scene("plain")
    sim = Simulator(scene, scene.build_parameters({"growth_speed": 3}), seed=2)
    sim.run(120)
    rows = np.arange(sim.cells.n)
    assert len(rows) > 40
    mates = sim.stages["conjugation"].mates
    many = mates(rows)
    few = [m for k in range(0, len(rows), 8) for m in mates(rows[k:k + 8])]
    assert len(many) == len(few) == len(rows)
    for r, (a, b) in enumerate(zip(many, few, strict=True)):
        assert np.array_equal(a, b), r
    # and they are exactly the cells whose rods touch (pymunk contacts with walls excluded)
    ra, rb, _ = sim.world.contacts()
    pairs = {(min(a, b), max(a, b)) for a, b in zip(ra.tolist(), rb.tolist(), strict=True)
             if a >= 0 and b >= 0}
    assert sum(len(m) for m in many) == 2 * len(pairs) > 0
