"""The row rule and its one assembly: the numbers it gives, the text the generated follower
step is written from (the same formula), and the share of a split row."""
import numpy as np
import pytest

from coord_ros.core.row_rule import (allowance, assemble, BARRIER, MotionOptions, NAGUMO,
                                     nagumo_active, Source, SPLIT_SHARE)


def test_allowance_is_the_barrier_bound():
    """``J F u <= -(rate + alpha (g + margin))``: a row at its boundary may not grow faster
    than ``-rate - alpha margin``; a row well inside may grow."""
    assert allowance(5.0, 0.0, 0.01, 0.2) == pytest.approx(-0.2 - 0.05)
    assert allowance(5.0, -1.0, 0.01, 0.0) == pytest.approx(4.95)


def test_source_text_evaluates_to_the_numbers(rng=np.random.default_rng(3)):
    """The generated step's formulas are the rule's own: evaluating the text the rule writes
    gives the rule's numbers bit for bit, and the active-set test agrees with the mask."""
    for _ in range(200):
        gain, value, margin, rate, tol = rng.normal(size=5)
        tol = abs(tol) * 1e-2
        text = allowance(gain, Source('v'), margin, Source('a + b'))
        got = eval(text, {'v': value, 'a': rate / 2, 'b': rate - rate / 2})
        assert got == allowance(gain, value, margin, (rate / 2) + (rate - rate / 2))
        active = eval(nagumo_active(Source('v'), tol), {'v': value})
        assert active == bool(nagumo_active(np.array([value]), tol)[0])


def test_assemble_splits_equalities_and_keeps_the_active_set():
    values = np.array([0.1, -0.5, -1e-4, 0.2])
    rate = np.array([0.0, 0.1, -0.2, 0.3])
    gain = np.array([2.0, 5.0, 5.0, 5.0 * SPLIT_SHARE])
    margin = np.full(4, 1e-3)
    A = np.array([[1.0, 0.0]])
    G = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
    rows = assemble(A, G, values, rate, gain, margin, 1, BARRIER, 1e-3)
    full = -rate - gain * (values + margin)
    np.testing.assert_array_equal(rows.b, full[:1])
    np.testing.assert_array_equal(rows.h, full[1:])
    assert rows.keep is None and rows.G is G
    nag = assemble(A, G, values, rate, gain, margin, 1, NAGUMO, 1e-3)
    # rows 2 and 3 are within the active set (g >= -1e-3), row 1 (g = -0.5) is not
    np.testing.assert_array_equal(nag.keep, [False, True, True])
    np.testing.assert_array_equal(nag.G, G[1:])
    np.testing.assert_array_equal(nag.values, values[2:])
    # an order picks G's rows among the layout's
    order = np.array([3, 1])
    picked = assemble(A, G[[2, 0]], values, rate, gain, margin, 1, BARRIER, 1e-3, order)
    np.testing.assert_array_equal(picked.h, full[order])


def test_options_know_their_mode():
    assert MotionOptions(mode=NAGUMO).nagumo and not MotionOptions().nagumo
    with pytest.raises(ValueError, match='mode must be'):
        MotionOptions(mode='cbf')
