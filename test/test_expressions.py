import math

import pytest

from coord_ros.core.errors import ExpressionError
from coord_ros.core.expressions import compile_scalar, parse, time_function


def test_formula_evaluates_like_python_math():
    fn = compile_scalar(parse('2*sin(t) + x**2 - atan2(y, x)', ('t', 'x', 'y')), ('t', 'x', 'y'))
    assert fn(0.3, 1.5, -0.2) == pytest.approx(2 * math.sin(0.3) + 2.25 - math.atan2(-0.2, 1.5))


def test_time_function_has_exact_derivative():
    f, df = time_function('2*cos(2*t) + 0.5*t')
    assert f(1.0) == pytest.approx(2 * math.cos(2.0) + 0.5)
    assert df(1.0) == pytest.approx(-4 * math.sin(2.0) + 0.5)


@pytest.mark.parametrize('text', [
    "__import__('os').system('echo pwned')",
    'x.__class__',
    '(lambda: 1)()',
    "open('/etc/passwd')",
    'eval("1")',
    '[x for x in (1,)]',
    "'a string'",
    'x if t else 1',
    'x[0]',
    '9**9**9**9',
])
def test_unsafe_or_foreign_syntax_is_rejected(text):
    with pytest.raises(ExpressionError):
        parse(text, ('x', 't'))


def test_unknown_symbol_gets_a_suggestion():
    with pytest.raises(ExpressionError, match="did you mean 'theta'"):
        parse('thetta + 1', ('x', 'theta'))


def test_caret_is_explained():
    with pytest.raises(ExpressionError, match=r'use \*\*'):
        parse('x^2', ('x',))


def test_numbers_are_accepted_but_not_bools():
    assert float(parse(2.5, ())) == 2.5
    with pytest.raises(ExpressionError):
        parse(True, ())
