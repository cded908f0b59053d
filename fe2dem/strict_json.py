"""JSON that a strict parser reads: no NaN, no Infinity.

A value that is undefined (a relative error with a zero reference, a ratio of two zero
loads) is written as ``null``, and the dictionary that holds it gains an ``"undefined"``
entry giving the reason::

    {"error_T_max_rel": null,
     "undefined": {"error_T_max_rel": "T0 = 0: no thermal load, relative error undefined"}}

A demo states the reason where the value is computed, with :class:`Undefined` (a NaN
that carries its reason) or :func:`ratio`. Any other non-finite float that reaches the
writer is also written as ``null``, with the reason "not a finite number (nan); no reason
recorded" and a warning on stderr: a forgotten NaN shows in the file as what it is
without costing the run its summary.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import PurePath

import numpy as np


class Undefined(float):
    """A NaN that says why: ``Undefined("T0 = 0: no thermal load")``.

    Arithmetic keeps the reason (``100 * u`` is still undefined, for the same reason),
    and formatting prints ``undefined`` whatever the format spec.
    """

    def __new__(cls, reason: str):
        obj = super().__new__(cls, math.nan)
        obj.reason = str(reason)
        return obj

    def __format__(self, spec: str) -> str:
        return "undefined"

    def __repr__(self) -> str:
        return f"Undefined({self.reason!r})"

    def _same(self, *other):
        return Undefined(self.reason)

    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _same
    __truediv__ = __rtruediv__ = __pow__ = __neg__ = __abs__ = _same


def ratio(numerator: float, denominator: float, reason: str) -> float:
    """``numerator / denominator`` as a float, or :class:`Undefined` (``reason``) when
    the denominator is zero or the result is not finite."""
    if denominator == 0 or not math.isfinite(numerator / denominator):
        return Undefined(reason)
    return float(numerator / denominator)


def _reason(value: float) -> str:
    return getattr(value, "reason", None) or (
        f"not a finite number ({float(value)!r}); no reason recorded")


def _clean(value, where: str, unexplained: list[str]):
    """(JSON-ready value, [(sub-path, reason), ...]) of one value."""
    if isinstance(value, dict):
        return to_strict(value, where, unexplained), []
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (list, tuple)):
        items, reasons = [], []
        for i, v in enumerate(value):
            c, r = _clean(v, f"{where}[{i}]", unexplained)
            items.append(c)
            reasons += [(f"[{i}]{p}", why) for p, why in r]
        return items, reasons
    if isinstance(value, float) and not math.isfinite(value):
        if not hasattr(value, "reason"):
            unexplained.append(where)
        return None, [("", _reason(value))]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value, []
    if isinstance(value, PurePath):
        return str(value), []
    raise TypeError(f"summary field {where}: {type(value).__name__} is not JSON data")


def to_strict(data: dict, where: str = "", unexplained: list[str] | None = None) -> dict:
    """A copy of ``data`` with every non-finite float replaced by ``None`` and its reason
    recorded under ``"undefined"`` of the enclosing dictionary; NumPy values become
    Python values."""
    unexplained = [] if unexplained is None else unexplained
    out, undefined = {}, dict(data.get("undefined", {}))
    for key, value in data.items():
        if key == "undefined":
            continue
        out[key], reasons = _clean(value, f"{where}.{key}" if where else str(key), unexplained)
        for path, why in reasons:
            undefined[f"{key}{path}"] = why
    if undefined:
        out["undefined"] = undefined
    return out


def dumps(data: dict) -> str:
    """Strict JSON text of ``data`` (see the module docstring); warns on stderr about
    non-finite values that came without a reason."""
    unexplained: list[str] = []
    text = json.dumps(to_strict(data, "", unexplained), indent=2, allow_nan=False)
    if unexplained:
        print(f"warning: written as null without a recorded reason (not finite): "
              f"{', '.join(unexplained)}", file=sys.stderr)
    return text


def loads(text: str):
    """Parse JSON strictly: ``NaN``, ``Infinity`` and ``-Infinity`` are refused."""
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)
