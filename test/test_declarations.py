"""Models and constraint families describe themselves: the loader, its messages and the docs
follow their declarations, and a new family is one class plus one registry line."""
import numpy as np
import pytest

from coord_ros.core import constraints
from coord_ros.core.constraints.base import Batch, Constraint, Evaluation, INEQUALITY
from coord_ros.core.declarations import constraint_table, Param, REQUIRED
from coord_ros.core.errors import ScenarioError
from coord_ros.core.models import REGISTRY as MODELS
from coord_ros.core.scenario import parse_scenario
from coord_ros.core.simulation import simulate


def doc(constraint, vehicles=None):
    return {'dt': 0.05, 'duration': 1.0, 'vehicles': vehicles or [
        {'id': 'a', 'model': 'unicycle', 'initial': [0, 0, 0], 'nominal': {'v': '1'}},
        {'id': 'b', 'model': 'unicycle', 'initial': [-2, 0, 0], 'nominal': {'v': '1'}}],
        'constraints': [constraint]}


def test_every_family_and_model_declares_what_the_docs_need():
    for name, cls in constraints.REGISTRY.items():
        assert cls.type_name == name and cls.doc and cls.rows_doc and cls.roles
        assert all(isinstance(p, Param) for p in cls.params)
    for name, cls in MODELS.items():
        assert cls.kind == name and cls.doc


@pytest.mark.parametrize('constraint,message', [
    ({'type': 'visibility', 'target': 'a', 'observer': 'b', 'angle': 4.0},
     r'angle: must be in \(0, pi\), got 4.0'),
    ({'type': 'separation', 'between': ['a', 'b'], 'distanse': 1}, "did you mean 'distance'"),
    ({'type': 'separation', 'between': ['a', 'b']}, 'distance: missing'),
    ({'type': 'distance_band', 'between': ['a', 'b'], 'lower': -1, 'upper': 1},
     r'lower: must be >= 0'),
    ({'type': 'expression', 'between': ['a', 'b'], 'expr': 'x_i', 'kind': 'maybe'},
     "kind: must be 'inequality' or 'equality'"),
    ({'type': 'separation', 'vehicle': 'a', 'distance': 1}, 'couples two vehicles'),
    ({'type': 'distance', 'target': 'a', 'distance': 1}, 'unknown key'),
])
def test_loader_messages_come_from_the_declarations(constraint, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(doc(constraint), 'decl')


def test_model_parameters_are_declared():
    with pytest.raises(ScenarioError, match=r'wheelbase: must be > 0'):
        parse_scenario(doc({'type': 'separation', 'between': ['a', 'b'], 'distance': 0.5}, [
            {'id': 'a', 'model': 'car', 'wheelbase': 0, 'initial': [0, 0, 0, 0]},
            {'id': 'b', 'model': 'unicycle', 'initial': [-2, 0, 0]}]), 'decl')
    with pytest.raises(ScenarioError, match="model 'unicycle' takes no 'speed'"):
        parse_scenario(doc({'type': 'separation', 'between': ['a', 'b'], 'distance': 0.5}, [
            {'id': 'a', 'model': 'unicycle', 'speed': 1, 'initial': [0, 0, 0]},
            {'id': 'b', 'model': 'unicycle', 'initial': [-2, 0, 0]}]), 'decl')


class Corridor(Constraint):
    """A new family written in a test: ``|y_i| <= w`` (stay in a corridor), one class."""

    kind = INEQUALITY
    type_name = 'corridor'
    units = 'm'
    row_labels = ('left', 'right')
    params = (Param('width', unit='m', low=0.0, open_low=True, doc='half-width w'),)
    roles = ('vehicle',)
    doc = '`|y| <= w`'
    rows_doc = '`left`, `right` [m]'

    def __init__(self, name, vehicles, models, width=REQUIRED):
        super().__init__(name, vehicles, models)
        self.width = float(width)
        self.iy, self.n = models[0].index('y'), models[0].n_states

    def evaluate(self, p_i, p_j=None, t=0.0):
        y = p_i[self.iy]
        left, right = [0.0] * self.n, [0.0] * self.n
        left[self.iy], right[self.iy] = -1.0, 1.0
        return Evaluation([-y - self.width, y - self.width], [left, right], None, [0.0, 0.0])


def test_a_new_family_is_one_class_and_one_registry_line(monkeypatch):
    monkeypatch.setitem(constraints.REGISTRY, 'corridor', Corridor)
    vehicles = [{'id': 'a', 'model': 'unicycle', 'initial': [0, 0, 0.4],
                 'nominal': {'v': '1'}}]
    sc = parse_scenario(doc({'type': 'corridor', 'vehicle': 'a', 'width': 0.2}, vehicles),
                        'corridor')
    rec = simulate(sc)
    y = rec.states[:rec.steps_done, 1]
    assert np.all(np.abs(y) <= 0.2 + 1e-9) and rec.feasible_steps() == rec.steps_done
    assert '| `corridor` | `vehicle` | `width` [m] > 0 |' in constraint_table(
        constraints.REGISTRY)
    with pytest.raises(ScenarioError, match=r"did you mean 'width'"):
        parse_scenario(doc({'type': 'corridor', 'vehicle': 'a', 'widht': 0.2}, vehicles), 'c')
    # the default batch kernel (a loop over evaluate) serves the layout
    kernel = Corridor.compile_batch([sc.task.constraints[0]])
    assert isinstance(kernel(np.array([[0.0, 0.1, 0.0]]), None, 0.0), Batch)
