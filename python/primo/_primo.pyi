"""Types of primo's native module (python/src/lib.rs). The package ``primo`` re-exports it."""

import os
from typing import Any, Literal, Mapping, Optional, Sequence, Union, final

import numpy as np
import numpy.typing as npt

__version__: str

__all__ = [
    "BlockedError",
    "BudgetError",
    "Drive",
    "DriveRun",
    "InfeasibleError",
    "InputError",
    "Library",
    "NoCandidateError",
    "NoConvergenceError",
    "NoPlanError",
    "OutputError",
    "Plan",
    "Planner",
    "PrimitiveType",
    "PrimoError",
    "Request",
    "Selection",
    "SolverError",
    "Step",
    "drive",
    "import_commonroad",
    "_time_rust_plans",
    "__version__",
]

_Array = npt.NDArray[np.float64]
#: A request: a ``Request``, a scenario file's path, scenario TOML text (a string that names
#: no file and has a newline or ``=``) or a dict in the scenario file's layout (docs/scenario.md).
_RequestLike = Union["Request", str, "os.PathLike[str]", dict[str, Any]]
_Point = tuple[float, float]
#: Two numbers: a tuple, a list or a numpy array of two.
_Pair = Union[Sequence[float], npt.NDArray[np.float64]]

class PrimoError(Exception):
    """Any error of primo. ``kind`` is the command line's error kind (docs/errors.md),
    ``status`` its exit status; the message is the crate's."""

    kind: Optional[str]
    status: Optional[int]
    #: The command line's JSON error keys beside kind and message (``limit``,
    #: ``smallest_feasible``, ``obstacle``, ``t``, ``path``, ...; docs/errors.md).
    details: dict[str, Any]

class InputError(PrimoError):
    """The input is wrong: a malformed or missing file, a bad value, an unknown type (2)."""

class OutputError(PrimoError):
    """An output could not be written (4)."""

class NoPlanError(PrimoError):
    """No plan was found (3); the subclass says why."""

class InfeasibleError(NoPlanError):
    """No plan keeps the limits, proven; the message names the smallest feasible limit."""

class BlockedError(NoPlanError):
    """An obstacle blocks the plan: it cannot avoid it within the limits."""

class BudgetError(NoPlanError):
    """The optimiser's work budget or time limit ran out."""

class NoConvergenceError(NoPlanError):
    """An iteration did not settle."""

class SolverError(NoPlanError):
    """The convex solver stopped."""

class NoCandidateError(NoPlanError):
    """``sequence = "auto"``: no candidate was planned at all."""

    #: The selection that ranks the candidates with why each failed (from ``Planner.plan``).
    selection: "Selection"

@final
class PrimitiveType:
    """One learned primitive type and its figures."""

    @property
    def id(self) -> str: ...
    @property
    def j(self) -> int:
        """The number of basis shapes."""
    @property
    def q(self) -> int:
        """The number of demonstrations it was learned from, Q."""
    @property
    def kernels(self) -> int:
        """The number of kernels."""
    @property
    def duration(self) -> float:
        """The demonstrations' mean duration, s."""
    @property
    def duration_range(self) -> _Point:
        """The demonstrations' durations, (min, max), s."""
    @property
    def speed_range(self) -> _Point:
        """The demonstrations' start speeds, (min, max), m/s."""
    @property
    def goal(self) -> _Point:
        """The mean goal (end point in the start's frame), m."""
    @property
    def singular_values(self) -> tuple[list[float], list[float]]:
        """The singular values of the demonstrated forcing, (x, y)."""
    def to_dict(self) -> dict[str, Any]:
        """The whole type (the fields of its TOML file)."""

@final
class Library:
    """A primitive library: a directory of learned types."""

    @staticmethod
    def load(path: Union[str, "os.PathLike[str]"]) -> "Library":
        """Loads and validates the library in directory ``path`` (``InputError``)."""
    @property
    def path(self) -> str: ...
    def types(self) -> list[str]:
        """The ids of its types, sorted."""
    def get(self, id: str) -> PrimitiveType:
        """The type ``id`` (an unknown id is an ``InputError`` naming the known ones)."""
    def __len__(self) -> int: ...

@final
class Request:
    """A planning request, validated by the crate's scenario reader."""

    def __new__(cls, request: _RequestLike) -> "Request": ...
    @staticmethod
    def load(path: Union[str, "os.PathLike[str]"]) -> "Request": ...
    @staticmethod
    def from_toml(text: str, name: str = "<string>") -> "Request": ...
    @staticmethod
    def from_dict(d: dict[str, Any]) -> "Request": ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def file(self) -> Optional[str]: ...
    @property
    def library(self) -> Optional[str]:
        """The library directory it names (relative to its file), if any."""
    @property
    def dt(self) -> float:
        """The output interval, s."""
    @property
    def warnings(self) -> list[str]:
        """What the scenario reader warns of (``primo plan``'s ``warning: ...`` lines)."""
    @property
    def selects(self) -> bool:
        """Whether its sequence is chosen by selection (``sequence = "auto"``)."""

@final
class Plan:
    """A planned trajectory: samples as numpy arrays (a copy each time they are read)."""

    @property
    def t(self) -> _Array: ...
    @property
    def x(self) -> _Array: ...
    @property
    def y(self) -> _Array: ...
    @property
    def vx(self) -> _Array: ...
    @property
    def vy(self) -> _Array: ...
    @property
    def ax(self) -> _Array: ...
    @property
    def ay(self) -> _Array: ...
    @property
    def heading(self) -> _Array: ...
    @property
    def speed(self) -> _Array: ...
    @property
    def a_lon(self) -> _Array: ...
    @property
    def a_lat(self) -> _Array: ...
    @property
    def jerk(self) -> _Array: ...
    @property
    def curvature(self) -> _Array: ...
    @property
    def dt(self) -> float: ...
    def __len__(self) -> int: ...
    @property
    def ok(self) -> bool:
        """Keeps every limit, touches nothing, meets its goal (the command line's exit 0)."""
    @property
    def problems(self) -> list[str]:
        """Why it is not a success (the command line's exit-1 reasons)."""
    @property
    def verdict(self) -> dict[str, Any]:
        """``{"status": 0 or 1, "problems": [...]}``, as ``primo plan --json``."""
    @property
    def compliant(self) -> Optional[bool]: ...
    @property
    def metrics(self) -> dict[str, Any]: ...
    @property
    def goal(self) -> Optional[dict[str, Any]]:
        """The goal region's judgement, part by part; None without a goal."""
    @property
    def collision(self) -> Optional[dict[str, Any]]: ...
    @property
    def optimiser(self) -> Optional[dict[str, Any]]: ...
    @property
    def figures(self) -> dict[str, Any]:
        """Every figure ``primo plan --json`` prints for a plan."""
    @property
    def request(self) -> Request: ...
    def to_csv(self) -> str: ...
    def to_json(self) -> str: ...
    def write(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes the samples (``.csv`` or ``.json``) atomically (``OutputError``)."""
    def commonroad_solution(self, computation_time: float = 0.0) -> str:
        """The CommonRoad solution XML of a plan of an imported CommonRoad problem."""

@final
class Selection:
    """Every candidate of a ``sequence = "auto"`` request, ranked."""

    @property
    def best(self) -> Optional[Plan]: ...
    @property
    def closest(self) -> Optional[Plan]: ...
    @property
    def plan(self) -> Optional[Plan]:
        """The plan ``primo plan`` returns: the best, else the closest to the goal."""
    @property
    def ranking(self) -> list[dict[str, Any]]: ...

@final
class Planner:
    """The embedded planner (thread-safe; planning releases the GIL)."""

    def __new__(cls, library: Union[Library, str, "os.PathLike[str]"]) -> "Planner": ...
    @property
    def library(self) -> Library: ...
    def plan(self, request: _RequestLike) -> Plan:
        """Plans as ``primo plan`` does (``NoPlanError``, ``InputError``)."""
    def select(self, request: _RequestLike) -> Selection: ...
    def replan(self, previous: Plan, position: _Pair, heading: float, speed: float) -> Plan: ...
    def clear(self) -> None: ...
    @property
    def cached_bases(self) -> int: ...

@final
class Step:
    """One closed-loop step's result."""

    @property
    def plan(self) -> Plan: ...
    @property
    def how(self) -> Literal["planned", "kept", "braking"]: ...
    @property
    def why(self) -> Optional[str]: ...

@final
class Drive:
    """A request driven in a closed loop."""

    def __new__(
        cls,
        planner: Planner,
        request: _RequestLike,
        horizon: Optional[float] = None,
        replan: Literal["when_needed", "always"] = "when_needed",
    ) -> "Drive": ...
    def step(
        self,
        t: float,
        position: _Pair,
        velocity: _Pair,
        acceleration: _Pair = ...,  # [0.0, 0.0]
        obstacles: Optional[Sequence[Mapping[str, Any]]] = None,
    ) -> Step: ...
    @property
    def request(self) -> Request: ...

@final
class DriveRun:
    """A whole closed-loop drive, as ``primo drive`` runs it."""

    @property
    def executed(self) -> Plan: ...
    @property
    def ended(self) -> Literal["goal", "time"]: ...
    @property
    def cycles(self) -> list[dict[str, Any]]: ...
    @property
    def cycle_ms(self) -> list[float]: ...
    @property
    def seams(self) -> Optional[dict[str, Any]]: ...
    @property
    def deviation(self) -> Optional[dict[str, float]]: ...

def drive(
    planner: Planner,
    request: _RequestLike,
    hz: float = 10.0,
    horizon: Optional[float] = None,
    prediction: Literal["constant_velocity", "recorded"] = "constant_velocity",
    prediction_horizon: float = ...,  # 3 s: primo::eval::drive::PREDICTION_HORIZON
    replan: Literal["when_needed", "always"] = "when_needed",
    noise_position: float = 0.0,
    noise_speed: float = 0.0,
    seed: int = 1,
) -> DriveRun: ...
def import_commonroad(
    xml: str,
    library: Library,
    problem: Optional[int] = None,
    search: Literal["proposals", "wide"] = "proposals",
    name: str = "<commonroad>",
) -> Request: ...
def _time_rust_plans(planner: Planner, request: Request, n: int) -> list[float]: ...
