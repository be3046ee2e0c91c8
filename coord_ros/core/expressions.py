"""Safe formulas: strings from scenario files turned into sympy expressions and fast functions.

sympy's ``sympify``/``parse_expr`` evaluate Python, so a scenario file must never reach them.
Here a string is parsed with :mod:`ast` and walked node by node; only numbers, the allowed
symbols, arithmetic (``+ - * / **``) and a fixed list of math functions are turned into sympy
objects. Anything else (attributes, subscripts, lambdas, strings, unknown names) is rejected
with an :class:`~coord_ros.core.errors.ExpressionError` that says what and where.

sympy is imported when the first formula is parsed, not with this module: it takes about
half a second, which a robot's process whose scenario has no formula does not pay.
"""
import ast
import difflib
import functools
import math

from coord_ros.core.errors import ExpressionError

#: Functions a formula may call: its name -> sympy's (:func:`functions`).
_FUNCTIONS = {'sin': 'sin', 'cos': 'cos', 'tan': 'tan', 'asin': 'asin', 'acos': 'acos',
              'atan': 'atan', 'atan2': 'atan2', 'sinh': 'sinh', 'cosh': 'cosh',
              'tanh': 'tanh', 'exp': 'exp', 'log': 'log', 'sqrt': 'sqrt', 'abs': 'Abs',
              'sign': 'sign', 'min': 'Min', 'max': 'Max'}
#: Named constants a formula may use: its name -> sympy's.
_CONSTANTS = {'pi': 'pi', 'e': 'E'}
#: The names of the functions a formula may call.
FUNCTIONS = tuple(sorted(_FUNCTIONS))
#: The names of the constants a formula may use.
CONSTANTS = tuple(sorted(_CONSTANTS))


def sympy():
    """The sympy module (imported on first use)."""
    import sympy as module
    return module


@functools.lru_cache(maxsize=1)
def _table():
    """``(functions, constants)``: the whitelist as sympy objects, by formula name."""
    sp = sympy()
    return ({k: getattr(sp, v) for k, v in _FUNCTIONS.items()},
            {k: getattr(sp, v) for k, v in _CONSTANTS.items()})


_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a ** b,
}
_MAX_LENGTH = 2000


def parse(text, symbols):
    """Parse ``text`` into a sympy expression over ``symbols``.

    Args:
        text: the formula, a string (a bare int or float is accepted too).
        symbols: the names the formula may use, e.g. ``('x', 'y', 'theta', 't')``.

    Returns:
        A sympy expression whose free symbols are among ``symbols``.

    Raises:
        ExpressionError: the formula is not a number or a string, does not parse, or uses
            anything outside the whitelist.
    """
    if isinstance(text, bool):
        raise ExpressionError(f'expected a formula or a number, got {text!r}')
    if isinstance(text, (int, float)):
        if not math.isfinite(text):
            raise ExpressionError(f'the number {text!r} is not finite')
        return sympy().Float(text) if isinstance(text, float) else sympy().Integer(text)
    if not isinstance(text, str):
        raise ExpressionError(f'expected a formula or a number, got {type(text).__name__}')
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(f'formula longer than {_MAX_LENGTH} characters')
    if '^' in text:
        raise ExpressionError(f'{text!r}: use ** for powers, not ^')
    try:
        tree = ast.parse(text.strip(), mode='eval')
    except SyntaxError as exc:
        raise ExpressionError(f'{text!r} does not parse: {exc.msg}') from None
    table = {name: sympy().Symbol(name, real=True) for name in symbols}
    return _Builder(text, table).visit(tree.body)


class _Builder:
    """Walks an :mod:`ast` tree and builds the sympy expression; rejects everything else."""

    def __init__(self, text, table):
        self.text = text
        self.table = table

    def fail(self, what):
        raise ExpressionError(f'{self.text!r}: {what}')

    def visit(self, node):
        if isinstance(node, ast.Constant):
            value = node.value
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.fail(f'only numbers are allowed as literals, not {value!r}')
            return sympy().Integer(value) if isinstance(value, int) else sympy().Float(value)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            left, right = self.visit(node.left), self.visit(node.right)
            if isinstance(node.op, ast.Pow) and right.is_number and abs(float(right)) > 64:
                self.fail('exponents larger than 64 are not allowed')
            return _BINARY[type(node.op)](left, right)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.visit(node.operand)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Call):
            return self.call(node)
        self.fail(f'{type(node).__name__} is not allowed (numbers, symbols, + - * / ** and '
                  f'the functions {", ".join(sorted(FUNCTIONS))} only)')

    def name(self, ident):
        if ident in self.table:
            return self.table[ident]
        if ident in _CONSTANTS:
            return _table()[1][ident]
        known = sorted(self.table) + sorted(CONSTANTS)
        hint = difflib.get_close_matches(ident, known + sorted(FUNCTIONS), n=1)
        extra = f"; did you mean '{hint[0]}'?" if hint else ''
        self.fail(f"unknown symbol '{ident}' (allowed: {', '.join(known)}){extra}")

    def call(self, node):
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            shown = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            hint = difflib.get_close_matches(shown, sorted(FUNCTIONS), n=1)
            extra = f"; did you mean '{hint[0]}'?" if hint else ''
            self.fail(f"'{shown}' is not an allowed function{extra}")
        if node.keywords:
            self.fail('keyword arguments are not allowed')
        args = [self.visit(arg) for arg in node.args]
        try:
            return _table()[0][node.func.id](*args)
        except TypeError:
            self.fail(f"wrong number of arguments to '{node.func.id}'")


def compile_scalar(expr, symbols):
    """Turn a sympy expression into a fast function of floats (``math`` backend).

    The function takes the values of ``symbols`` positionally and returns a float.
    """
    args = [sympy().Symbol(name, real=True) for name in symbols]
    return sympy().lambdify(args, expr, modules='math')


def compile_vector(exprs, symbols):
    """Compile a list of expressions into one function returning a tuple of floats."""
    args = [sympy().Symbol(name, real=True) for name in symbols]
    return sympy().lambdify(args, tuple(exprs), modules='math')


def time_function(text, name='formula'):
    """A formula of ``t`` turned into ``(f, df/dt)``, both fast functions of a float ``t``.

    Used for references and time-varying offsets (the paper's ``v_r(t)``, ``u_r(t)``).
    """
    try:
        expr = parse(text, ('t',))
    except ExpressionError as exc:
        raise ExpressionError(f'{name}: {exc}') from None
    t = sympy().Symbol('t', real=True)
    return compile_scalar(expr, ('t',)), compile_scalar(sympy().diff(expr, t), ('t',))


@functools.lru_cache(maxsize=4096)
def compiled_formula(text, symbols):
    """``parse`` + ``compile_scalar``, once per distinct ``(text, symbols)`` (a fleet of
    vehicles with one nominal formula compiles it once)."""
    return compile_scalar(parse(text, symbols), symbols)


@functools.lru_cache(maxsize=4096)
def compiled_formula_numpy(text, symbols):
    """The same formula as :func:`compiled_formula`, compiled for numpy arrays (evaluated
    for a whole group of vehicles at once)."""
    args = [sympy().Symbol(name, real=True) for name in symbols]
    return sympy().lambdify(args, parse(text, symbols), modules='numpy')
