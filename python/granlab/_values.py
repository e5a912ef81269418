"""Sweep axis values, in the CLI's syntax as well as Python's (client/args.cc).

An axis is ``None`` (the base scene's value), a number, a sequence of numbers
(or a numpy array), or a string in the CLI's syntax: ``"0.5"``, a list
``"0.1,0.3,0.9"``, a range ``"a:b:step"`` with b included (``"0.1:1.0:0.1"``
is ten values, the same doubles as typing them, hence the same scene hashes
as the CLI's), or lists of ranges.
"""

from __future__ import annotations

import math
import numbers
import re
from typing import List, Optional

from .errors import UsageError

MAX_AXIS_VALUES = 100000
_NUMBER = re.compile(r"^-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")


def _trim(s: str) -> str:
    return s.strip(" \t")


def parse_double(text: str) -> Optional[float]:
    t = _trim(text)
    if t.startswith("+"):
        t = t[1:]
    if not _NUMBER.match(t):
        return None
    v = float(t)
    return v if math.isfinite(v) else None


def format_double(v: float) -> str:
    for prec in range(1, 18):
        s = "%.*g" % (prec, v)
        if float(s) == v:
            return s
    return "%.17g" % v


def _decimals(t: str) -> int:
    t = _trim(t)
    if "e" in t or "E" in t:
        return -1
    dot = t.find(".")
    return 0 if dot < 0 else len(t) - dot - 1


def _round_to(v: float, places: int) -> float:
    if 0 <= places <= 17:
        return float("%.*f" % (places, v))
    return float("%.15g" % v)


def _parse_range(option: str, item: str, out: List[float]) -> None:
    parts = item.split(":")
    bad = f"{option}: '{item}' is not a range a:b:step (e.g. 0.1:1.0:0.1)"
    if len(parts) != 3:
        raise UsageError(bad)
    ta, tb, ts = parts
    a, b, step = parse_double(ta), parse_double(tb), parse_double(ts)
    if a is None or b is None or step is None:
        raise UsageError(bad)
    if step == 0:
        raise UsageError(f"{option}: range '{item}' has step 0")
    span = (b - a) / step
    tol = 1e-9
    if span < -tol:
        raise UsageError(f"{option}: range '{item}' is empty: going from {_trim(ta)} by {_trim(ts)} "
                         f"never reaches {_trim(tb)}")
    n_real = math.floor(span + tol * max(1.0, abs(span))) + 1.0
    if not n_real <= MAX_AXIS_VALUES:
        raise UsageError(f"{option}: range '{item}' gives more than {MAX_AXIS_VALUES} values")
    n = int(n_real)
    ds = [_decimals(ta), _decimals(tb), _decimals(ts)]
    places = -1 if min(ds) < 0 else max(ds)
    for i in range(n):
        v = a if i == 0 else _round_to(a + float(i) * step, places)
        if i + 1 == n and abs(v - b) <= tol * max(abs(step), abs(b)):
            v = b
        out.append(v)


def parse_values(option: str, text: str) -> List[float]:
    """The CLI's ``--mu`` syntax: values, lists and ranges."""
    if not _trim(text):
        raise UsageError(f"{option}: needs a value, a list a,b,c or a range a:b:step")
    out: List[float] = []
    for raw in text.split(","):
        item = _trim(raw)
        if not item:
            raise UsageError(f"{option}: '{text}' has an empty list item")
        if ":" in item:
            _parse_range(option, item, out)
        else:
            v = parse_double(item)
            if v is None:
                raise UsageError(f"{option}: '{item}' is not a number (expected a value, a list a,b,c "
                                 "or a range a:b:step)")
            out.append(v)
        if len(out) > MAX_AXIS_VALUES:
            raise UsageError(f"{option}: more than {MAX_AXIS_VALUES} values")
    seen = set()
    for v in out:
        if v in seen:
            raise UsageError(f"{option}: value {format_double(v)} is given twice in '{text}'")
        seen.add(v)
    return out


def _items(value, option: str, expected: str):
    """enumerate(value) for a sequence; a UsageError naming what was expected otherwise."""
    try:
        return list(enumerate(value))
    except TypeError:
        raise UsageError(f"{option}: expected {expected}, got {type(value).__name__}") from None


def axis(option: str, value) -> List[float]:
    """An axis argument as a list of floats ([] = not given). The server checks ranges."""
    if value is None:
        return []
    if isinstance(value, str):
        return parse_values(option, value)
    if isinstance(value, bool):
        raise UsageError(f"{option}: {value!r} is not a number")
    if isinstance(value, numbers.Real):
        return [float(value)]
    out = []
    for i, v in _items(value, option, "a number, a sequence of numbers or a range string 'a:b:step'"):
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise UsageError(f"{option}[{i}]: {v!r} is not a number")
        out.append(float(v))
    return out


def rotation(value) -> List[bool]:
    """``True``/``False``, ``"on"``, ``"off"``, ``"both"`` or a sequence of booleans."""
    if value is None:
        return []
    if isinstance(value, bool):
        return [value]
    if isinstance(value, str):
        t = _trim(value)
        if t in ("on", "true", "yes"):
            return [True]
        if t in ("off", "false", "no"):
            return [False]
        if t == "both":
            return [False, True]
        raise UsageError(f"rotation: '{value}' is not one of on, off, both")
    out = []
    for i, v in _items(value, "rotation", "True/False, 'on', 'off', 'both' or a sequence"):
        if isinstance(v, bool):
            out.append(v)
        elif v in ("on", "off"):
            out.append(v == "on")
        else:
            raise UsageError(f"rotation[{i}]: {v!r} is not True/False or 'on'/'off'")
    return out


def cycles(value):
    """(count, until_stationary) from ``None``, a positive int or ``"until_stationary"``."""
    if value is None:
        return None
    if isinstance(value, str):
        t = _trim(value)
        if t == "until_stationary":
            return (0, True)
        try:
            n = int(t)
        except ValueError:
            n = 0
    elif isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise UsageError(f"cycles: {value!r} is not a positive number of cycles or 'until_stationary'")
    else:
        n = int(value)
    if n < 1:
        raise UsageError(f"cycles: {value!r} is not a positive number of cycles or 'until_stationary'")
    return (n, False)
