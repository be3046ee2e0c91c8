"""Theorems 1-3 decided exactly; Algorithm 1 as written; conflicts and singularities named."""
import math

import numpy as np

from coord_ros.core.algorithm1 import algorithm1
from coord_ros.core.constraints import Distance, VisibilityCone
from coord_ros.core.feasibility import check
from coord_ros.core.models import ConstantSpeedUnicycle, Unicycle
from coord_ros.core.system import centralized_system, follower_system
from coord_ros.core.task import Task, Vehicle
from helpers import leader_follower_pair, sparse_rows


def assert_witness_admissible(system, result, tol=1e-9):
    x = result.witness
    assert np.allclose(system.A @ x, system.b, atol=tol)
    assert np.all(system.G @ x <= system.h + tol)


def corner_case():
    """Follower on both the band's upper edge and the cone's edge while the leader pulls away
    and sideways: it must drive forward *and* turn, so no single K_l suffices."""
    task = leader_follower_pair([0.0, 0.0, math.pi / 4], [-2.0, 0.0, -0.4])
    P = task.initial_state()
    leader_velocity = np.array([1.0, 1.0, 0.0])    # |v| = sqrt 2 along its heading pi/4
    return follower_system(task, 'follower', P, leader_velocity, active_tol=1e-9)


def test_exact_check_finds_a_motion_where_algorithm1_does_not():
    system = corner_case()
    assert set(system.ineq_names) == {'band.upper', 'view'}
    exact = check(system)
    assert exact.feasible and exact.margin > 0
    assert_witness_admissible(system, exact)
    th = -0.4
    paper_basis = np.array([[math.cos(th), math.sin(th), 0.0], [0.0, 0.0, 1.0]]).T
    heuristic = algorithm1(system, basis=paper_basis)
    assert not heuristic.feasible
    # the witness genuinely combines both vector fields
    w = np.linalg.lstsq(paper_basis, exact.witness, rcond=None)[0]
    assert abs(w[0]) > 1e-3 and abs(w[1]) > 1e-3


def test_algorithm1_agrees_when_one_vector_field_suffices():
    task = leader_follower_pair([0.0, 0.0, 0.0], [-2.0, 0.0, 0.0])
    system = follower_system(task, 'follower', task.initial_state(), np.array([1.0, 0, 0]),
                             active_tol=1e-9)
    assert system.ineq_names == ('band.upper',)
    result = algorithm1(system, basis=np.array([[1.0, 0, 0], [0, 0, 1.0]]).T)
    assert result.feasible
    assert_witness_admissible(system, result)


def test_infeasible_follower_names_the_conflict():
    """A constant-speed follower (1 m/s) on the band's upper edge cannot keep up with a leader
    running away at 3 m/s."""
    task = leader_follower_pair([0.0, 0.0, 0.0], [-2.0, 0.0, 0.0],
                                follower_model=ConstantSpeedUnicycle(1.0))
    system = follower_system(task, 'follower', task.initial_state(), np.array([3.0, 0, 0]),
                             active_tol=1e-9)
    result = check(system)
    assert not result.feasible and result.witness is None
    assert 'band.upper' in result.conflict
    assert any(name.startswith('kinematics:follower') for name in result.conflict)
    assert 'view' not in result.conflict          # irrelevant row filtered out
    d = result.to_dict()
    assert d['feasible'] is False and d['conflict'] == list(result.conflict)


def test_singular_direction_of_remark_singB_is_reported():
    """Constant-speed vehicle ahead, unicycle facing sideways (<a_12, b_2> = 0): the distance
    cannot be kept, and the rank drop is named."""
    m1, m2 = ConstantSpeedUnicycle(1.0), Unicycle()
    vehicles = [Vehicle('v1', m1, (1.5, 0.0, 0.0)), Vehicle('v2', m2, (0.0, 0.0, math.pi / 2))]
    task = Task(vehicles, [Distance('d', ('v1', 'v2'), (m1, m2), 1.5)])
    result = check(centralized_system(task, task.initial_state()))
    assert not result.feasible and not result.equalities_consistent
    assert 'd' in result.conflict
    assert any('rank drop' in s for s in result.singularities)


def test_uncontrollable_active_row_is_reported():
    """On the band edge, a constant-speed follower's distance rate does not depend on its only
    input (steering); the result says so."""
    task = leader_follower_pair([0.0, 0.0, 0.0], [-2.0, 0.0, 0.0],
                                follower_model=ConstantSpeedUnicycle(1.0))
    system = follower_system(task, 'follower', task.initial_state(), np.array([3.0, 0, 0]),
                             active_tol=1e-9)
    result = check(system)
    assert any('band.upper' in s and 'no admissible motion' in s for s in result.singularities)


def test_zero_distance_is_a_named_singularity():
    m = Unicycle()
    vehicles = [Vehicle('a', m, (0.0, 0.0, 0.0)), Vehicle('b', m, (0.0, 0.0, 0.3))]
    task = Task(vehicles, [VisibilityCone('view', ('a', 'b'), (m, m), 0.4)])
    result = check(centralized_system(task, task.initial_state()))
    assert any('zero distance' in s for s in result.singularities)


def test_no_active_inequality_gives_particular_solution():
    task = leader_follower_pair([0.0, 0.0, 0.0], [-1.5, 0.0, 0.0])
    system = follower_system(task, 'follower', task.initial_state(), np.zeros(3))
    result = check(system)
    assert result.feasible and result.active == ()
    assert result.null_space.shape == (3, 2)
    assert np.allclose(system.A @ result.null_space, 0.0)


def test_the_null_space_block_by_block_equals_one_svd():
    """A fleet's rows decompose into blocks of the variables they couple; deciding them
    block by block gives one SVD's rank, consistency, Kbar and null space (its projector),
    on random block systems with dependent rows, free columns and inconsistent right sides."""
    from coord_ros.core.null_space import solve_equalities
    rng = np.random.default_rng(7)
    for _ in range(300):
        m, n = int(rng.integers(0, 12)), int(rng.integers(1, 20))
        A = sparse_rows(rng, m, n)
        if m > 1 and rng.random() < 0.3:
            A[-1] = A[0]                                   # a dependent row
        b = rng.normal(size=m) if rng.random() < 0.5 else A @ rng.normal(size=n)
        one, blocks = (solve_equalities(A, b, blocks=k) for k in (False, True))
        assert (one.rank, one.consistent) == (blocks.rank, blocks.consistent)
        np.testing.assert_allclose(blocks.particular, one.particular, atol=1e-9)
        np.testing.assert_allclose(blocks.basis @ blocks.basis.T, one.basis @ one.basis.T,
                                   atol=1e-9)
        np.testing.assert_allclose(blocks.basis.T @ blocks.basis, np.eye(blocks.kappa),
                                   atol=1e-9)
        if m:
            np.testing.assert_allclose(A @ blocks.basis, 0.0, atol=1e-9)
