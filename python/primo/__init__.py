"""primo: the motion-primitive planner, from Python.

Load a library of learned primitive types, plan requests (scenario TOML files, TOML text or
dicts in the same layout), read the plan's samples as numpy arrays, drive a request in a
closed loop, and plan CommonRoad problems on commonroad-io's own objects
(:mod:`primo.commonroad`). The planning is primo's Rust library, called in-process with the
GIL released.

>>> import primo
>>> planner = primo.Planner(primo.Library.load("library"))
>>> plan = planner.plan("scenarios/double_lane_change.toml")
>>> plan.t.shape
(101,)

Errors are exceptions, one class per error kind of the command line's contract
(docs/errors.md): :class:`InputError` (exit 2), :class:`OutputError` (exit 4), and
:class:`NoPlanError` (exit 3) with its subclasses :class:`InfeasibleError`,
:class:`BlockedError`, :class:`BudgetError`, :class:`NoConvergenceError`,
:class:`SolverError`, :class:`NoCandidateError`; all derive from :class:`PrimoError` and carry
``kind`` and ``status`` as class attributes.
"""

from . import _primo
from ._primo import *  # noqa: F401,F403 (the classes, exceptions and functions; typed in _primo.pyi)

__version__ = _primo.__version__
__all__ = [name for name in _primo.__all__ if not name.startswith("_")]
