"""Distributions of a Monte Carlo study: parsing ``("uniform", low, high)`` and the like, and the
draws, from one generator per key seeded by ``[seed, crc32(key)]`` (adding a key leaves the draws of the
others unchanged)."""

from __future__ import annotations

import math
import sys
import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..system import Config
from .keys import key_kind, python_scalar

__all__ = ["DISTRIBUTIONS", "parse_distribution", "key_rng", "draw"]

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")


def parse_distribution(key: str, spec, cls=Config) -> tuple[str, tuple]:
    """("uniform", lo, hi) etc. (a tuple or a TOML array) -> (name, args), validated for ``key``, a
    key of the configuration class ``cls``."""
    if isinstance(spec, Mapping):
        raise ConfigError(f"distribution of {key}: write it as an array, e.g. [\"uniform\", 2.5, 7.5]")
    if isinstance(spec, (str, bytes)) or not isinstance(spec, Sequence) or not spec:
        raise ConfigError(f"distribution of {key} = {spec!r}: must be (name, parameters...), name one of "
                          + ", ".join(DISTRIBUTIONS))
    name, args = spec[0], tuple(spec[1:])
    if name not in DISTRIBUTIONS:
        raise ConfigError(f"distribution of {key}: unknown {name!r}; known: " + ", ".join(DISTRIBUTIONS))
    if name == "choice":
        values = args[0] if len(args) == 1 and isinstance(args[0], (list, tuple)) else list(args)
        values = [python_scalar(v) for v in values]
        if not values:
            raise ConfigError(f"distribution of {key}: choice needs at least one value")
        return name, (values,)
    if len(args) != 2:
        raise ConfigError(f"distribution of {key}: {name} takes 2 numbers, got {list(args)!r}")
    a, b = args
    for v in (a, b):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"distribution of {key}: {name} parameters must be finite numbers, "
                              f"got {list(args)!r}")
    a, b = float(a), float(b)
    if key_kind(key, cls) is not float:
        raise ConfigError(f"distribution of {key}: {name} draws real numbers but {key} is a "
                          f"{key_kind(key, cls).__name__}; use ('choice', [values])")
    if name == "normal" and b < 0:
        raise ConfigError(f"distribution of {key}: normal sigma = {b!r} must be >= 0")
    if name in ("uniform", "loguniform") and a > b:
        raise ConfigError(f"distribution of {key}: {name} low = {a!r} > high = {b!r}")
    if name == "loguniform" and a <= 0:
        raise ConfigError(f"distribution of {key}: loguniform low = {a!r} must be > 0")
    # the draws are computed in floats: a span (or a mean + 10 sigma) beyond the float range overflows
    if name == "uniform" and not math.isfinite(b - a):
        raise ConfigError(f"distribution of {key}: uniform [{a!r}, {b!r}]: high - low = inf is beyond "
                          f"the float range; the span must be <= {sys.float_info.max:.4g}")
    if name == "normal" and not math.isfinite(abs(a) + 10.0 * b):
        raise ConfigError(f"distribution of {key}: normal mean = {a!r}, sigma = {b!r}: |mean| + 10 sigma "
                          f"must be <= {sys.float_info.max:.4g} (the draws would overflow)")
    return name, (a, b)


def key_rng(seed: int, key: str) -> np.random.Generator:
    """The generator of ``key``'s draws: seeded by ``[seed, crc32(key)]``, independent of other keys."""
    return np.random.default_rng([seed, zlib.crc32(key.encode())])


def draw(name: str, args: tuple, n: int, rng: np.random.Generator) -> list | np.ndarray:
    """``n`` draws of a parsed distribution ``(name, args)`` from ``rng`` (an array, or a list for choice)."""
    if name == "uniform":
        return rng.uniform(args[0], args[1], n)
    if name == "normal":
        return rng.normal(args[0], args[1], n)
    if name == "loguniform":
        return np.exp(rng.uniform(math.log(args[0]), math.log(args[1]), n))
    values = args[0]
    return [values[i] for i in rng.integers(0, len(values), n)]
