"""The control-affine vehicle model ``p' = f0(p) + F(p) u`` (paper eq. (1))."""
from abc import ABC, abstractmethod

import numpy as np

from coord_ros.core.codistribution import affine_codistribution
from coord_ros.core.errors import ModelError
from coord_ros.core.models.planar import find_planar_motion


class VehicleModel(ABC):
    """A control-affine vehicle: state ``p`` (``state_names``), inputs ``u`` (``input_names``).

    Subclasses give the drift ``f0`` and the input matrix ``F`` (columns ``f_1 .. f_l``). The
    kinematic codistribution ``Omega_K p' = T_K`` (paper eq. (8)) defaults to the numerical
    annihilator of ``F``; built-in models override it with the paper's closed forms.

    Attributes:
        kind: registry name of the model (``unicycle``, ``car``, ...).
        state_names: names of the state entries, e.g. ``('x', 'y', 'theta')``.
        input_names: names of the inputs, e.g. ``('v', 'omega')``.
    """

    kind = 'abstract'
    state_names = ()
    input_names = ()
    #: declared parameters (:class:`~coord_ros.core.declarations.Param`) and one line of doc
    params = ()
    doc = ''
    #: True when ``f0 = 0`` everywhere (lets the hot path skip ``J f0``).
    drift_free = False
    #: ``F' F`` when it does not depend on the state (lets the hot path reuse it), else None.
    constant_gram = None

    @property
    def n_states(self):
        return len(self.state_names)

    @property
    def n_inputs(self):
        return len(self.input_names)

    def index(self, state):
        """Position of a named state in ``p``; raises :class:`ModelError` if absent."""
        try:
            return self.state_names.index(state)
        except ValueError:
            raise ModelError(f'model {self.kind!r} has no state {state!r} '
                             f'(its states: {", ".join(self.state_names)})') from None

    def has_states(self, *names):
        return all(name in self.state_names for name in names)

    @abstractmethod
    def drift(self, p):
        """``f0(p)``, shape ``(n,)`` [state units / s]."""

    @abstractmethod
    def input_matrix(self, p):
        """``F(p) = [f_1 .. f_l]``, shape ``(n, l)``."""

    def vector_fields(self, p):
        """``(f0, F)`` at ``p``; one call where both are needed."""
        return self.drift(p), self.input_matrix(p)

    def vector_fields_floats(self, p):
        """``(f0, columns of F)`` as Python lists (``f0`` is ``None`` when drift-free): the
        single follower's hot path works on floats. Default: from :meth:`vector_fields`."""
        f0, F = self.vector_fields(p)
        return (None if self.drift_free else f0.tolist()), F.T.tolist()

    def vector_fields_batch(self, X):
        """``(f0, F)`` at ``N`` states at once: ``X`` ``(N, n)`` -> ``(N, n)``, ``(N, n, l)``.

        Used by the compiled row layout (:mod:`coord_ros.core.layout`) for every vehicle of a
        model at once; this default loops over :meth:`vector_fields`, built-in models
        override it with array formulas (tested equal to the loop).
        """
        pairs = [self.vector_fields(p) for p in X]
        n, m = self.n_states, self.n_inputs
        if not pairs:
            return np.zeros((0, n)), np.zeros((0, n, m))
        return np.array([f for f, _ in pairs]), np.array([F for _, F in pairs])

    def velocity_batch(self, X, U):
        """``p' = f0 + F u`` at ``N`` states and inputs at once (``(N, n)``, ``(N, l)``), e.g.
        for RK4 over a fleet; default from :meth:`vector_fields_batch`."""
        f0, F = self.vector_fields_batch(X)
        return f0 + np.einsum('nij,nj->ni', F, U)

    def batch_key(self):
        """Vehicles whose models have equal keys share one :meth:`vector_fields_batch` call."""
        return (type(self), repr(sorted(self.describe().items())))

    def planar_motion(self):
        """How its inputs carry planar motion (:class:`~coord_ros.core.models.planar.
        PlanarMotion`), or ``None``: what the go-to-point law, the deadlock resolution and
        twist commands read. Default: found from the vector fields
        (:func:`~coord_ros.core.models.planar.find_planar_motion`), once."""
        try:
            return self._planar_motion
        except AttributeError:
            self._planar_motion = find_planar_motion(self, self.heading_state())
            return self._planar_motion

    def heading_state(self):
        """The name of the state the model declares its heading, or ``None`` (then every
        state but ``x, y`` is tried)."""
        return None

    def planar_speed_bound(self, lower, upper):
        """An upper bound on the planar speed ``|(x', y')|`` at any state, over the inputs
        in ``[lower, upper]`` (what neighbour pruning, :mod:`coord_ros.core.pruning`, needs);
        from :meth:`planar_motion` where the model has one, else ``inf`` (as where the
        inputs are unbounded, or it drifts in a current)."""
        motion = self.planar_motion()
        return float('inf') if motion is None else motion.speed_bound(lower, upper)

    def codistribution(self, p):
        """``(Omega_K, T_K)`` with ``Omega_K F = 0``, ``Omega_K f0 = T_K`` (paper eq. (8))."""
        f0, F = self.vector_fields(p)
        return affine_codistribution(f0, F)

    def input_map(self, p):
        """A left inverse ``W`` of ``F`` (``W F = I``): ``u = W (p' - f0)`` for admissible p'."""
        return np.linalg.pinv(self.input_matrix(p))

    def velocity(self, p, u):
        """``p' = f0(p) + F(p) u``."""
        f0, F = self.vector_fields(p)
        return f0 + F @ np.asarray(u, dtype=float)

    def inputs_from_velocity(self, p, pdot):
        """The inputs that produce ``pdot`` (least squares) and the residual ``|f0 + F u - pdot|``.

        A residual above round-off means ``pdot`` violates the kinematics ``Omega_K p' = T_K``.
        """
        f0, F = self.vector_fields(p)
        target = np.asarray(pdot, dtype=float) - f0
        u, *_ = np.linalg.lstsq(F, target, rcond=None)
        return u, float(np.linalg.norm(F @ u - target))

    def check_state(self, p, what='state'):
        """``p`` as a float array of the right size, or :class:`ModelError`."""
        arr = np.asarray(p, dtype=float)
        if arr.shape != (self.n_states,):
            raise ModelError(f'{what} of a {self.kind} needs {self.n_states} values '
                             f'({", ".join(self.state_names)}), got shape {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise ModelError(f'{what} of a {self.kind} has a non-finite value: {arr.tolist()}')
        return arr

    def describe(self):
        """Parameters as a plain dict (what a scenario file would say)."""
        return {'model': self.kind}

    def __repr__(self):
        params = ', '.join(f'{k}={v!r}' for k, v in self.describe().items() if k != 'model')
        return f'{type(self).__name__}({params})'
