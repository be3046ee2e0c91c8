"""Coordination constraints (one module per family) and their registry."""
from coord_ros.core.constraints.base import Constraint, EQUALITY, Evaluation, INEQUALITY
from coord_ros.core.constraints.distance import Distance, DistanceBand, Separation
from coord_ros.core.constraints.expression import ExpressionConstraint
from coord_ros.core.constraints.formation import RelativePosition
from coord_ros.core.constraints.heading import Heading, HeadingBand
from coord_ros.core.constraints.reference import InputReference
from coord_ros.core.constraints.state_bounds import StateBand
from coord_ros.core.constraints.visibility import Bearing, VisibilityCone

#: Scenario ``type`` -> constraint family (its parameters and roles are its declarations).
REGISTRY = {cls.type_name: cls for cls in (
    Distance, DistanceBand, Separation, Heading, HeadingBand, Bearing, VisibilityCone,
    RelativePosition, InputReference, ExpressionConstraint, StateBand,
)}
__all__ = ['Constraint', 'Evaluation', 'EQUALITY', 'INEQUALITY', 'Distance', 'DistanceBand',
           'Separation', 'Heading', 'HeadingBand', 'Bearing', 'VisibilityCone', 'RelativePosition',
           'InputReference', 'ExpressionConstraint', 'StateBand', 'REGISTRY']
