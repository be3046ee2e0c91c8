"""Coordination constraints (one module per family) and their registry."""
from coord_ros.core.constraints.base import Constraint, EQUALITY, Evaluation, INEQUALITY
from coord_ros.core.constraints.distance import Distance, DistanceBand, Separation
from coord_ros.core.constraints.expression import ExpressionConstraint
from coord_ros.core.constraints.formation import RelativePosition
from coord_ros.core.constraints.heading import Heading, HeadingBand
from coord_ros.core.constraints.reference import InputReference
from coord_ros.core.constraints.state_bounds import StateBand
from coord_ros.core.constraints.visibility import Bearing, VisibilityCone

#: Scenario ``type`` -> (class, number of vehicles, required parameters, optional parameters).
REGISTRY = {
    'distance': (Distance, 2, ('distance',), ()),
    'distance_band': (DistanceBand, 2, ('lower', 'upper'), ()),
    'separation': (Separation, 2, ('distance',), ()),
    'heading': (Heading, 2, (), ('offset',)),
    'heading_band': (HeadingBand, 2, ('lower', 'upper'), ()),
    'bearing': (Bearing, 2, ('lower', 'upper'), ()),
    'visibility': (VisibilityCone, 2, ('angle',), ()),
    'relative_position': (RelativePosition, 2, ('offset',), ()),
    'reference': (InputReference, 1, ('inputs',), ()),
    'expression': (ExpressionConstraint, (1, 2), ('expr',), ('kind',)),
    'state_band': (StateBand, 1, ('state', 'lower', 'upper'), ()),
}

__all__ = ['Constraint', 'Evaluation', 'EQUALITY', 'INEQUALITY', 'Distance', 'DistanceBand',
           'Separation', 'Heading', 'HeadingBand', 'Bearing', 'VisibilityCone', 'RelativePosition',
           'InputReference', 'ExpressionConstraint', 'StateBand', 'REGISTRY']
