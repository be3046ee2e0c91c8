"""QP backends, one module each (the qpsolvers layout). Each module declares a
:class:`~coord_ros.core.qp.backend.Backend` as ``BACKEND`` and imports its library at import
time; :mod:`coord_ros.core.qp.solvers` registers those that import."""
