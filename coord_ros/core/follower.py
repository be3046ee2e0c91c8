"""One follower's per-period problem (Theorem 3) on the hot path.

The motion QP of :class:`~coord_ros.core.motion.MotionProgram` for one deciding vehicle whose
leader's motion is given, on the same compiled :class:`~coord_ros.core.layout.RowLayout`
(same rows, order, names, gains and margins). For its handful of rows the layout is filled on
Python floats by a step generated once for this layout (:mod:`.follower_codegen`: each
constraint's scalar ``evaluate``, then straight-line row products, closed forms when no solver
is needed, else DAQP on preallocated arrays through
:func:`~coord_ros.core.qp.backend.daqp_stacked`; ``BENCHMARKS.md``: the generic
wrapper alone would cost more than the step). ``test/test_layout.py`` compares this path with
the bulk path on every constraint family and model.

When DAQP finds no solution (an infeasible or singular step) the step falls back to the bulk
path, which relaxes the problem and reports slack (:func:`~.motion.solve_motion`).

A tree's pair rows off its edges (:meth:`~coord_ros.core.task.Task.off_edge`: separation
between siblings, cousins, two subtrees) join the follower's QP with their partners as known
vehicles: half a row with the partner's state only (the reciprocal split), or the whole row
given the motion of a partner that cannot give way; the generated step reads them too.
"""
import dataclasses
from operator import mul

import numpy as np

from coord_ros.core.follower_codegen import generate, plan_of
from coord_ros.core.motion import MotionProgram
from coord_ros.core.qp.solvers import BACKENDS


class FollowerProgram:
    """``step(states, leader_velocity, t, nominal=None) -> Motion`` for vehicle ``vid``.

    It remembers the inputs it returned last (``held``, the predictor of sampled equalities,
    see :mod:`coord_ros.core.motion`); :meth:`reset` forgets them.

    Args:
        task: the :class:`~coord_ros.core.task.Task`.
        vid: the deciding vehicle (a follower, or a root with no leader).
        options: :class:`~coord_ros.core.motion.MotionOptions`.
        nominal: ``nominal(p, p_leader, v_leader, t) -> p'_nom`` (a list or array), used when
            a step is given no nominal input of its own.
    """

    def __init__(self, task, vid, options, nominal):
        self.task, self.vid, self.options, self.nominal = task, vid, options, nominal
        vehicle = task.by_id[vid]
        self.model = vehicle.model
        self.leader = vehicle.leader
        #: its rows (:class:`~coord_ros.core.task.KeptRows`): with its leader, its own and
        #: the tree's pair rows off its edges
        self.kept = kept = task.kept(vid)
        self.constraints = kept.constraints
        self.partners, self.whole = kept.partners, kept.whole
        # one vehicle's handful of rows: no pruning, so the float path (every row) and the
        # bulk path build the same QP
        self.program = MotionProgram(task, (vid,), self.constraints,
                                     dataclasses.replace(options, prune=False), kept.known,
                                     sparse=False, shares=kept.shares)
        lay = self.layout = self.program.layout
        self.row_names = lay.names
        self.ineq_names = lay.ineq_names
        self._direct = options.solver in ('auto', 'daqp') and 'daqp' in BACKENDS
        self._reg = options.regularization * np.eye(self.model.n_inputs)
        #: the frozen description of its problem that the float step is generated from
        self.plan = plan_of(task, vid, options, lay, kept)
        #: the inputs this vehicle held over the last period (the sampled-equality predictor)
        self.held = None
        # with state equalities and a sample time the step takes the bulk path, where the
        # zero-order-hold correction lives (motion.MotionProgram.build)
        self._discrete = self.program.discrete
        self._fast = None
        if self._direct and lay.n_rows and not self._discrete:
            self._fast = generate(self.plan, nominal, self._hessian)

    def __call__(self, states, leader_velocity, t, nominal=None, partner_velocities=None):
        """The motion of this step; ``nominal`` (the vehicle's nominal inputs ``u_nom``, in
        its model's input order) overrides the program's nominal for this step;
        ``partner_velocities``: ``{id: p'}`` of the partners in :attr:`whole` (the others'
        states in ``states`` suffice)."""
        if self._fast is not None:
            motion = self._fast(states, leader_velocity, t, nominal, partner_velocities)
            if motion is not None:
                self.held = motion.inputs
                return motion
        return self.bulk(states, leader_velocity, t,
                         self.nominal_velocity(states, leader_velocity, t, nominal),
                         partner_velocities)

    def nominal_velocity(self, states, leader_velocity, t, nominal=None):
        """``p'_nom`` of this step: ``f0 + F u_nom`` for given inputs, else the program's."""
        p = np.asarray(states[self.vid], dtype=float)
        if nominal is not None:
            return self.model.velocity(p, nominal)
        leader = self.leader
        if leader is None:
            return self.nominal(p.tolist(), None, None, t)
        return self.nominal(p.tolist(), np.asarray(states[leader], dtype=float).tolist(),
                            np.asarray(leader_velocity, dtype=float).tolist(), t)

    def _hessian(self, Ft):
        return np.array([[sum(map(mul, a, b)) for b in Ft] for a in Ft]) + self._reg

    def known_velocity(self, leader_velocity, partner_velocities=None):
        """The known slots' velocities stacked (:meth:`KeptRows.known_velocity
        <coord_ros.core.task.KeptRows.known_velocity>`)."""
        return self.kept.known_velocity(leader_velocity, partner_velocities)

    def bulk(self, states, leader_velocity, t, nom, partner_velocities=None):
        """The general path on the same layout: numpy fill, solver by name, relaxation."""
        lay = self.layout
        X = lay.stack(states)
        kv = self.known_velocity(leader_velocity, partner_velocities)
        motion = self.program.step(X, t, np.asarray(nom, dtype=float), kv, self.held)
        self.held = motion.inputs
        return motion

    def reset(self):
        """Forget the inputs held over the last period (a new run)."""
        self.held = None
