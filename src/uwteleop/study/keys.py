"""Study keys and values: ``"section.key"`` or ``"section.key[i]"`` (a component of an array key),
their kinds, and the configuration of one run built from the base and a row of values.

A key belongs to a configuration class: the 1-DOF :class:`uwteleop.system.Config` (the default) or the
n-DOF :class:`uwteleop.ndof.NdofConfig` (``cls``); the functions that take a ``base`` configuration
use its class.  An n-DOF per-axis array (``environment.normal``, ``operator.f_op_amp1``, ...) has one
entry per task axis of the arm, so its components are bounded by the base's array, not the default's
(:func:`check_values`)."""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..system import Config

__all__ = ["parse_key", "key_kind", "overrides_for", "python_scalar", "config_for", "check_values",
           "as_array"]


def parse_key(key: str, cls=Config) -> tuple[str, int | None]:
    """``"asmc.K_d"`` -> ("asmc.K_d", None); ``"asmc.Gamma[2]"`` -> ("asmc.Gamma", 2); a key of the
    configuration class ``cls`` (ConfigError naming the key and what is allowed otherwise)."""
    if not isinstance(key, str):
        raise ConfigError(f"a study key must be 'section.key', got {key!r}")
    return _parse_str_key(key, cls)


@functools.lru_cache(maxsize=1024)
def _parse_str_key(key: str, cls) -> tuple[str, int | None]:
    comp = None
    name = key
    if key.endswith("]") and "[" in key:
        name, idx = key[:-1].split("[", 1)
        try:
            comp = int(idx)
        except ValueError:
            raise ConfigError(f"key {key!r}: the component index must be a whole number") from None
    section, field = cls.split_key(name)
    dotted = f"{section}.{field}"
    meta = cls.describe(dotted)
    default = meta["default"]
    # an array of free length (n-DOF per-axis arrays: metadata length None) is bounded by the base's
    free = isinstance(default, tuple) and "length" in meta and meta["length"] is None
    if isinstance(default, tuple):
        if comp is None:
            size = "an array" if free else f"an array of {len(default)}"
            raise ConfigError(f"key {key!r} is {size}: sweep or draw one component, "
                              f"e.g. '{dotted}[0]'")
        if free and comp < 0:
            raise ConfigError(f"key {key!r}: component index must be >= 0")
        if not free and not 0 <= comp < len(default):
            raise ConfigError(f"key {key!r}: component index must be in 0 .. {len(default) - 1}")
    elif comp is not None:
        raise ConfigError(f"key {key!r}: {dotted} is not an array, it has no components")
    return dotted, comp


def key_kind(key: str, cls=Config):
    """The Python type of a study key's value (float, int, bool or str), for configuration class
    ``cls``."""
    dotted, comp = parse_key(key, cls)
    default = cls.describe(dotted)["default"]
    if comp is None:
        return type(default)
    return type(default[min(comp, len(default) - 1)])    # a free-length array: its entries' type


def overrides_for(base: Config, row: Mapping[str, Any]) -> dict:
    """Dotted overrides for one run, components of array keys folded into their arrays."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        dotted, comp = parse_key(key, type(base))
        if comp is None:
            out[dotted] = value
        else:
            arr = list(out.get(dotted, base.get(dotted)))
            arr[comp] = value
            out[dotted] = arr
    return out


def python_scalar(v):
    """numpy scalars -> Python scalars (Config wants bool/int/float/str)."""
    return v.item() if isinstance(v, np.generic) else v


def config_for(base: Config, row: Mapping[str, Any]) -> Config:
    """``base`` (a 1-DOF Config or an NdofConfig) with the values of one run; equal to
    ``base.with_overrides(...)`` (tested for both), but only the sections that change are rebuilt and
    validated (a study builds thousands of these)."""
    by_section: dict[str, dict] = {}
    for key, value in row.items():
        dotted, comp = parse_key(key, type(base))
        section, name = dotted.split(".")
        fields = by_section.setdefault(section, {})
        value = python_scalar(value)
        if comp is not None:
            arr = list(fields.get(name, getattr(getattr(base, section), name)))
            arr[comp] = value
            value = arr
        fields[name] = value
    sections = {}
    for s, f in by_section.items():
        current = getattr(base, s)
        # the section's shorthands as with_overrides applies them (a new range on an acoustic link
        # moves its delays: blocks.channel.ChannelParams.expand)
        now = {fd.name: getattr(current, fd.name) for fd in dataclasses.fields(current)}
        f = type(current).expand(f, now)
        sections[s] = (current, f)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the boundary-layer warning: the study reports chattering
        return dataclasses.replace(base, **{s: dataclasses.replace(c, **f) for s, (c, f) in sections.items()})


def check_values(base: Config, key: str, values: Sequence) -> None:
    """Every value of ``key`` is valid for the Config (type, range, cross-field rules with the base)."""
    values = list(values)
    cls = type(base)
    kind = key_kind(key, cls)
    dotted, comp = parse_key(key, cls)
    if comp is not None and comp >= len(base.get(dotted)):
        n = len(base.get(dotted))
        raise ConfigError(f"key {key!r}: component index must be in 0 .. {n - 1} ({dotted} has {n} "
                          "entries in this scenario)")
    if kind is float and values and all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                                        for v in values):
        arr = np.asarray(values, dtype=float)
        bad = ~np.isfinite(arr)
        if bad.any():
            raise ConfigError(f"{key} = {arr[bad][0]!r}: must be a finite number")
        probe = sorted({float(arr.min()), float(arr.max())} | set(map(float, arr[:1])))
    else:
        probe = []
        for v in values:
            if v not in probe:
                probe.append(v)
    for v in probe:
        config_for(base, {key: v})


def as_array(values: list, key: str, cls=Config) -> np.ndarray:
    """The values of ``key`` (a key of ``cls``) as an array of its kind (float, bool, int64 or str)."""
    kind = key_kind(key, cls)
    if kind is float:
        return np.asarray(values, dtype=float)
    if kind is bool:
        return np.asarray(values, dtype=bool)
    if kind is int:
        return np.asarray(values, dtype=np.int64)
    return np.asarray(values, dtype=object).astype(str)
