"""Parameter fields and sections: the one validation machinery of every configuration.

A section is a frozen dataclass whose fields are made by :func:`P` (default, unit, one-line doc,
allowed range); :class:`Section` checks every field's type and range once, when the section is made,
with an error that names the key, the value and what is allowed.  Each block of the teleoperator
(``uwteleop.blocks``) declares its own sections with these; :class:`~uwteleop.config.base.ConfigBase`
composes sections into a configuration.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import field

import numpy as np

from ..errors import ConfigError, did_you_mean

__all__ = ["P", "Section"]


def P(default, unit: str = "", doc: str = "", *, gt=None, ge=None, le=None, choices=None,
      length=None, integer=False, why="", inf_ok=False):
    """A parameter field: default, unit, one-line doc and the allowed range (``why``: the reason of an
    upper bound, said in the error message; ``inf_ok``: +inf allowed, for a limit that is off by
    default)."""
    return field(default=default, metadata=dict(unit=unit, doc=doc, gt=gt, ge=ge, le=le,
                                                choices=choices, length=length, integer=integer,
                                                why=why, inf_ok=inf_ok))


def _kind(default):
    if isinstance(default, bool):
        return bool
    if isinstance(default, int):
        return int
    if isinstance(default, float):
        return float
    if isinstance(default, str):
        return str
    if isinstance(default, tuple):
        return tuple
    raise TypeError(default)


def _check_number(key: str, value, meta) -> None:
    try:
        finite = math.isfinite(value)
    except OverflowError:                       # an int beyond float range, e.g. 10**400
        finite = False
    if not finite and not (meta.get("inf_ok") and value == math.inf):
        raise ConfigError(f"{key} = {_r(value)}: must be a finite number"
                          + (" or inf (off)" if meta.get("inf_ok") else ""))
    lo_gt, lo_ge, hi_le = meta["gt"], meta["ge"], meta["le"]
    if lo_gt is not None and not value > lo_gt:
        raise ConfigError(f"{key} = {_r(value)}: must be > {lo_gt}")
    if lo_ge is not None and not value >= lo_ge:
        raise ConfigError(f"{key} = {_r(value)}: must be >= {lo_ge}")
    if hi_le is not None and not value <= hi_le:
        why = meta.get("why") or ""
        raise ConfigError(f"{key} = {_r(value)}: must be <= {hi_le}" + (f" ({why})" if why else ""))


def _r(v, limit: int = 80) -> str:
    """repr of a value for a one-line message, cut to ``limit`` characters."""
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def _is_bool(v) -> bool:
    return isinstance(v, (bool, np.bool_))


def _is_int(v) -> bool:
    """A whole number of any integer type (Python int, numpy int64, ...), not a bool."""
    return isinstance(v, numbers.Integral) and not _is_bool(v)


def _is_real(v) -> bool:
    """A real number of any type (Python int/float, numpy float32/int64, ...), not a bool."""
    return isinstance(v, numbers.Real) and not _is_bool(v)


def _coerce(key: str, value, f: dataclasses.Field):
    """Check type and range of one value; return it in its canonical Python type (numpy scalars are
    accepted where Python numbers are: ``np.float32(2.0)``, ``np.int64(3)``, ``np.bool_(True)``)."""
    meta = f.metadata
    kind = _kind(f.default)
    if kind is bool:
        if not _is_bool(value):
            raise ConfigError(f"{key} = {_r(value)}: must be true or false")
        return bool(value)
    if kind is int:
        if _is_int(value):
            value = int(value)
        elif _is_real(value) and math.isfinite(float(value)) and float(value).is_integer():
            value = int(float(value))
        else:
            raise ConfigError(f"{key} = {_r(value)}: must be a whole number")
        _check_number(key, value, meta)
        return value
    if kind is float:
        if not _is_real(value):
            raise ConfigError(f"{key} = {_r(value)}: must be a number")
        try:
            value = float(value)
        except OverflowError:
            raise ConfigError(f"{key} = {_r(value)}: must be a finite number") from None
        _check_number(key, value, meta)
        return value
    if kind is str:
        if not isinstance(value, str):
            allowed = ("one of " + ", ".join(meta["choices"])) if meta["choices"] else "a string"
            raise ConfigError(f"{key} = {_r(value)}: must be {allowed}")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ConfigError(f"{key} = {_r(value)}: must be one of {', '.join(meta['choices'])}")
        return str(value)
    # tuple of floats
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or isinstance(value, str):
        raise ConfigError(f"{key} = {_r(value)}: must be an array of {meta['length']} numbers")
    if meta["length"] is not None and len(value) != meta["length"]:
        raise ConfigError(f"{key} = {_r(value)}: must be an array of {meta['length']} numbers")
    out = []
    for i, v in enumerate(value):
        if not _is_real(v):
            raise ConfigError(f"{key}[{i}] = {_r(v)}: must be a number")
        try:
            v = float(v)
        except OverflowError:
            raise ConfigError(f"{key}[{i}] = {_r(v)}: must be a finite number") from None
        _check_number(f"{key}[{i}]", v, meta)
        out.append(v)
    return tuple(out)


class Section:
    """Mixin: per-field validation of a frozen parameter dataclass."""

    SECTION = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            key = f"{self.SECTION}.{f.name}"
            object.__setattr__(self, f.name, _coerce(key, getattr(self, f.name), f))

    @classmethod
    def expand(cls, keys: dict, current: dict | None = None) -> dict:
        """The keys of this section's table as a user gave them, completed where the section has a
        shorthand (a preset; ``uwteleop.blocks.channel``), given the section's ``current`` values that
        they replace (None: the defaults).  Default: as given."""
        return keys

    @classmethod
    def from_dict(cls, d: dict) -> Section:
        names = {f.name for f in dataclasses.fields(cls)}
        for k in d:
            if k not in names:
                raise ConfigError(
                    f"unknown key {cls.SECTION}.{k}{did_you_mean(k, names)}; allowed keys in "
                    f"[{cls.SECTION}]: " + ", ".join(sorted(names))
                )
        return cls(**d)

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}


_Section = Section   # the name n-DOF sections used before the split
