"""Vehicle models and their registry (one module per model)."""
from coord_ros.core.errors import ModelError
from coord_ros.core.models.base import VehicleModel
from coord_ros.core.models.car import Car
from coord_ros.core.models.constant_speed import ConstantSpeedUnicycle
from coord_ros.core.models.generic import GenericModel
from coord_ros.core.models.single_integrator import SingleIntegrator
from coord_ros.core.models.unicycle import Unicycle

#: Model kind -> model class (its parameters are its declarations, ``cls.params``).
REGISTRY = {cls.kind: cls for cls in (
    Unicycle, ConstantSpeedUnicycle, Car, SingleIntegrator, GenericModel,
)}


def make_model(kind, **params):
    """Build a model by registry name, e.g. ``make_model('car', wheelbase=0.5)``."""
    if kind not in REGISTRY:
        raise ModelError(f'unknown model {kind!r} (known: {", ".join(REGISTRY)})')
    cls = REGISTRY[kind]
    accepted = [p.name for p in cls.params]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ModelError(f'model {kind!r} takes no parameter {unknown[0]!r} '
                         f'(it takes: {", ".join(accepted) or "none"})')
    return cls(**params)


__all__ = ['VehicleModel', 'Unicycle', 'ConstantSpeedUnicycle', 'Car', 'GenericModel',
           'SingleIntegrator', 'REGISTRY', 'make_model']
