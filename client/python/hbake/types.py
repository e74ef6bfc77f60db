"""Typed answers of the daemon: a device (GET /v1/devices) and a plan (POST /v1/plans, and the
plan a job was made with). Each keeps the daemon's JSON in ``data`` for fields a newer daemon
adds."""
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional


@dataclass(frozen=True)
class Device:
    """One OpenCL device that can run bakes: this daemon's, or one of a daemon sharing its job
    store (docs/cluster.md).

    Attributes:
        id: the device's id on its daemon, as ``--devices`` and the spec's ``device`` take it
            (``pocl:0``).
        name: the driver's name for it.
        kind: ``cpu`` or ``gpu`` (the spec's ``device: cpu|gpu``).
        state: ``starting`` (building its kernels), ``idle`` or ``busy``.
        job: the id of the job it runs, or None.
        worker: the daemon it belongs to, ``host/pid`` (None from a daemon that does not say).
        qualified_id: ``host/id``, its name across a farm (None likewise).
        data: the daemon's JSON object for the device.
    """

    id: str
    name: str
    kind: str
    state: str
    job: Optional[str] = None
    worker: Optional[str] = None
    qualified_id: Optional[str] = None
    data: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Dict[str, Any]) -> "Device":
        """A Device from one entry of GET /v1/devices' ``devices``."""
        return cls(id=d.get("id", ""), name=d.get("name", ""), kind=d.get("kind", ""),
                   state=d.get("state", ""), job=d.get("job"), worker=d.get("worker"),
                   qualified_id=d.get("qualified_id"), data=d)


@dataclass(frozen=True)
class PlanEffect:
    """What the plan takes from the spec's scene (docs/method.md "Scenes").

    Attributes:
        name: ``hemisphere`` (no scene: every direction), ``light_range``, ``fixed_light`` or
            ``sky``.
        detail: the same in words, with the numbers that decided it.
    """

    name: str
    detail: str


@dataclass(frozen=True)
class PlanStage:
    """One stage the bake considered.

    Attributes:
        name: the stage (``horizon_integrate``, ``bounce``, ...).
        runs: whether the bake runs it.
        reason: why it runs or is skipped (a scene's skipped search names the map's steepest
            slope).
        seconds: its estimated time on the reference machine (cost model).
        bytes: the memory it allocates (cost model).
    """

    name: str
    runs: bool
    reason: str
    seconds: float
    bytes: int


@dataclass(frozen=True)
class Plan:
    """What a bake would run and why, with its estimated cost (POST /v1/plans; a job's
    ``plan``). Nothing is baked to make it.

    Attributes:
        effects: what the plan takes from the spec's scene.
        stages: every stage considered, in order, whether it runs or not.
        seconds: the whole bake's estimated time on the reference machine.
        bytes: the device and host memory the bake allocates.
        data: the daemon's JSON object for the plan.
    """

    effects: List[PlanEffect]
    stages: List[PlanStage]
    seconds: float
    bytes: int
    data: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, d: Dict[str, Any]) -> "Plan":
        """A Plan from the daemon's JSON (POST /v1/plans' answer, a job's ``plan``)."""
        return cls(effects=[PlanEffect(e.get("name", ""), e.get("detail", ""))
                            for e in d.get("effects", [])],
                   stages=[PlanStage(s.get("name", ""), bool(s.get("runs")), s.get("reason", ""),
                                     float(s.get("seconds") or 0.0), int(s.get("bytes") or 0))
                           for s in d.get("stages", [])],
                   seconds=float(d.get("seconds") or 0.0), bytes=int(d.get("bytes") or 0),
                   data=d)

    def stage(self, name: str) -> PlanStage:
        """The stage called `name`; KeyError when the plan has none."""
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)
