"""Configurations made of sections: the dict, TOML and override machinery.

:class:`ConfigBase` is shared by the 1-DOF teleoperator (:class:`uwteleop.system.Config`) and the n-DOF
one (``uwteleop.ndof.NdofConfig``); a configuration is a frozen dataclass with one section per block,
read from and written to TOML with one table per section, and the same ``section.key`` names work as
``--set section.key=value`` on the command line.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from ..errors import ConfigError, did_you_mean

__all__ = ["ConfigBase", "read_toml", "split_key", "parse_assignment", "check_timing"]


def read_limited(path: str | Path, what: str, limit: int, error=None) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them: a FIFO, a device (``/dev/zero``),
    a folder or a larger file is refused without reading it, so nothing blocks or fills memory.
    ``error(message)`` makes the exception (default ConfigError)."""
    import os
    import stat

    error = error or ConfigError
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                    else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise error(f"cannot read {what} {str(path)!r}: it is {kind}, not a regular file")
        chunks, size = [], 0
        while size <= limit:
            b = os.read(fd, min(1 << 20, limit + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
        if size > limit:
            raise error(f"cannot read {what} {str(path)!r}: larger than {limit >> 20} MiB, it is not one")
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_toml(path: str | Path, what: str = "config file") -> dict:
    """Read a TOML file into a dict; ConfigError naming the file if it cannot be read or parsed (a
    FIFO, a device or a file over 16 MiB is refused unread: see :func:`read_limited`)."""
    from ..limits import MAX_CONFIG_BYTES

    path = Path(path)
    data = read_limited(path, what, MAX_CONFIG_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"cannot read {what} {str(path)!r}: not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: nested too deeply") from None


def split_key(key: str, sections: dict) -> tuple[str, str]:
    """``"asmc.K_d"`` (or ``"asmc__K_d"``) -> ``("asmc", "K_d")``, checked against ``sections``
    (name -> section class), with a clear error otherwise."""
    section, name = _split_form(key)
    if section not in sections:
        raise ConfigError(
            f"key {key!r}: unknown section {section!r}{did_you_mean(section, sections)}; allowed: "
            + ", ".join(sections)
        )
    names = {f.name for f in dataclasses.fields(sections[section])}
    if name not in names:
        raise ConfigError(
            f"unknown key {section}.{name}{did_you_mean(name, names)}; allowed keys in [{section}]: "
            + ", ".join(sorted(names))
        )
    return section, name


def _split_form(key) -> tuple[str, str]:
    if not isinstance(key, str):
        raise ConfigError(f"a key must be 'section.key', got {key!r}")
    sep = "." if "." in key else "__"
    parts = key.split(sep)
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"key {key!r}: must be 'section.key', e.g. 'asmc.K_d'")
    return parts[0], parts[1]


def check_timing(sim, dob, max_samples: float) -> None:
    """Rules that tie the run and the observer to the control period T (MODEL.md)."""
    T = sim.T
    if sim.t_final < T:
        raise ConfigError(f"sim.t_final = {sim.t_final!r}: must be >= sim.T = {T!r}")
    if sim.t_final / T > max_samples:
        raise ConfigError(
            f"sim.t_final / sim.T = {sim.t_final / T:.3g}: must be <= {max_samples:.0e} samples"
        )
    if dob.enabled and dob.tau_c < 2.0 * T:
        raise ConfigError(
            f"dob.tau_c = {dob.tau_c!r}: must be >= 2 sim.T = {2.0 * T!r} "
            "(a Q filter as fast as the sampling is no observer, MODEL.md)"
        )


def checked_sections(cls):
    """Class decorator (above ``@dataclass``) of a configuration made of sections: its generated
    ``__init__`` first checks its arguments, so ``Config(sim=None)`` or ``Config(nosuch=1)`` is a
    ConfigError naming the section, the value and what is allowed, not an AttributeError or a
    TypeError from deep inside."""
    import functools

    init, names = cls.__init__, list(cls.SECTIONS)

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        if len(args) > len(names):
            raise ConfigError(f"{cls.__name__}(...): takes at most {len(names)} sections by position "
                              f"({', '.join(names)}), got {len(args)}")
        for k in kwargs:
            if k not in cls.SECTIONS:
                raise ConfigError(f"{cls.__name__}({k}=...): unknown section {k!r}{did_you_mean(k, names)}; "
                                  f"allowed: {', '.join(names)}")
        for k, v in [*zip(names, args, strict=False), *kwargs.items()]:    # fewer args: the rest default
            want = cls.SECTIONS[k]
            if not isinstance(v, want):
                shown = repr(v) if len(repr(v)) <= 60 else f"{type(v).__name__} ..."
                raise ConfigError(f"{cls.__name__}({k}={shown}): must be a {want.__name__} (the [{k}] "
                                  f"section), e.g. {want.__name__}(), or set single keys with "
                                  f"{cls.__name__}().with_overrides({{'{k}.KEY': value}})")
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls


class ConfigBase:
    """A configuration made of frozen sections (class attribute ``SECTIONS``: name -> section class):
    the dict, TOML and override machinery shared by the 1-DOF :class:`Config` and the n-DOF
    ``uwteleop.ndof.NdofConfig``."""

    SECTIONS: dict = {}

    @classmethod
    def split_key(cls, key: str) -> tuple[str, str]:
        return split_key(key, cls.SECTIONS)

    @classmethod
    def _check_tables(cls, d) -> None:
        if not isinstance(d, dict):
            raise ConfigError(f"a configuration must be a table of sections, got {type(d).__name__}")
        for name, keys in d.items():
            if name not in cls.SECTIONS:
                raise ConfigError(
                    f"unknown section [{name}]{did_you_mean(name, cls.SECTIONS)}; allowed: "
                    + ", ".join(f"[{s}]" for s in cls.SECTIONS)
                )
            if not isinstance(keys, dict):
                raise ConfigError(f"[{name}] must be a table of keys, got {keys!r}")

    @classmethod
    def from_dict(cls, d: dict):
        cls._check_tables(d)
        return cls(**{n: c.from_dict(c.expand(d.get(n, {}))) for n, c in cls.SECTIONS.items()})

    def to_dict(self) -> dict:
        return {n: getattr(self, n).to_dict() for n in self.SECTIONS}

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(cls, path: str | Path, base=None):
        """Read a TOML file; keys it does not set keep their value in ``base`` (default: defaults).
        An error in the file's content names the file."""
        data = read_toml(path, "config file")
        try:
            return (base or cls()).merged(data)
        except ConfigError as exc:
            raise ConfigError(f"config file {str(path)!r}: {exc}") from None

    def merged(self, d: dict):
        """A copy with the sections/keys of the nested dict ``d`` replaced."""
        self._check_tables(d)
        full = self.to_dict()
        for name, keys in d.items():
            full[name].update(self.SECTIONS[name].expand(keys, full[name]))
        return type(self).from_dict(full)

    def with_overrides(self, overrides: dict[str, Any]):
        """A copy with dotted keys replaced: ``{"asmc.K_d": 50.0, "sim.T": 5e-4}``."""
        nested: dict[str, dict] = {}
        for key, value in (overrides or {}).items():
            section, name = self.split_key(key)
            nested.setdefault(section, {})[name] = value
        return self.merged(nested)

    def get(self, key: str):
        section, name = self.split_key(key)
        return getattr(getattr(self, section), name)

    @classmethod
    def keys(cls) -> list[str]:
        """Every dotted key, in section order."""
        return [f"{s}.{f.name}" for s, c in cls.SECTIONS.items() for f in dataclasses.fields(c)]

    @classmethod
    def describe(cls, key: str) -> dict:
        """Unit, doc and allowed range of a dotted key."""
        section, name = cls.split_key(key)
        f = next(f for f in dataclasses.fields(cls.SECTIONS[section]) if f.name == name)
        return dict(f.metadata) | {"default": f.default}


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"asmc.K_d=50"`` -> ``("asmc.K_d", 50)``.  The value is read as a TOML value (numbers, true/false,
    arrays, quoted strings); a bare word is taken as a string (``slave.disturbance=damping``)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: must be section.key=value, e.g. asmc.K_d=50")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    _split_form(key)                  # its section and key are checked by the configuration it sets
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        low = raw.lower()
        if low in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
            value = float(low)
        else:
            value = raw
    return key, value
