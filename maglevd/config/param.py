"""The schema's leaf: ``Param``, one configuration key's default, type, unit and bounds."""
from dataclasses import dataclass
from typing import Any


NOT_SET = object()


@dataclass(frozen=True)
class Param:
    default: Any
    kind: str                 # float | int | bool | str | floats | ints | strs | events
    unit: str = ""
    doc: str = ""
    min: float | None = None  # inclusive
    max: float | None = None  # inclusive
    gt: float | None = None   # exclusive lower bound
    length: int | None = None
    choices: tuple = ()
    nullable: bool = False
    # the value that reproduces what the code did before this key existed: a log
    # written then has no such key, and replaying it must not take the new default
    absent: Any = NOT_SET


def _pos(default, unit, doc, **kw):
    """A float that must be > 0."""
    return Param(default, "float", unit, doc, gt=0.0, **kw)
