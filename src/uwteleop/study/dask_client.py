"""The Dask connection: a distributed Client to a scheduler by address, an existing Client, or a new
LocalCluster.

One deadline (``timeout`` seconds) covers the whole connection to an address, handshake included: a
plain TCP probe first connects and reads the scheduler's handshake (a Dask server sends it at once), so
a closed port, a listener that accepts and never answers, or one that answers with something that is
not Dask's framing fails within the deadline with one clear line, before distributed is asked to
connect (it would wait for ever for a silent peer, and try to allocate whatever size junk announces).
"""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import sys
import time

from ..errors import ConfigError, UwteleopError

MAX_HANDSHAKE_BYTES = 64 << 20     # a Dask handshake is a few hundred bytes; junk announces exabytes

__all__ = ["dask_client"]


@contextlib.contextmanager
def dask_client(scheduler, workers: int | None, timeout: float):
    """A distributed Client: to ``scheduler`` (address or Client), or to a new LocalCluster."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise ConfigError(f"the Dask path needs 'distributed': {exc}") from None
    if scheduler is not None and not isinstance(scheduler, str) and hasattr(scheduler, "submit"):
        yield scheduler
        return
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not math.isfinite(timeout) \
            or timeout <= 0:
        raise ConfigError(f"timeout = {timeout!r}: must be a number of seconds > 0")
    if scheduler in (None, "local"):
        if workers is not None and (isinstance(workers, bool) or not float(workers).is_integer()):
            raise ConfigError(f"workers = {workers!r}: must be a whole number >= 1")
        nw = int(workers) if workers is not None else 2
        if nw <= 0:
            raise ConfigError(f"workers = {workers!r}: must be >= 1")
        try:
            cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
        except RuntimeError as exc:
            # the worker processes start by re-importing the script that made them (multiprocessing's
            # spawn): a script without the guard starts the study again in each, and they die
            main = sys.modules.get("__main__")
            script = getattr(main, "__file__", None)
            hint = (f" the usual cause: a script that runs a study with workers = {nw} must start it "
                    f"under `if __name__ == \"__main__\":` (the worker processes re-import {script})"
                    if script else "")
            raise UwteleopError(f"workers = {nw}: the local Dask worker processes did not start "
                                f"({exc});{hint or ' see the lines above for the cause'}") from None
        try:
            with Client(cluster, set_as_default=False) as client:
                yield client
        finally:
            cluster.close()
        return
    if not isinstance(scheduler, str):
        raise ConfigError(f"scheduler = {scheduler!r}: must be an address like 'tcp://host:8786'")
    addr = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    deadline = time.monotonic() + timeout
    _probe(scheduler, addr, timeout, deadline)
    remaining = max(0.5, deadline - time.monotonic())
    try:
        client = Client(addr, timeout=f"{remaining}s", set_as_default=False)
    except ValueError as exc:
        raise ConfigError(f"scheduler = {scheduler!r}: not a valid address ({exc})") from None
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s "
                          f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                          "is it running, and is the address right?") from None
    try:
        yield client
    finally:
        client.close()


def _fail(scheduler: str, timeout: float, why: str):
    return ConfigError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s ({why}); "
                       "is it running, and is the address right?")


def _read_exact(sock, n: int, deadline: float, scheduler: str, timeout: float) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise _fail(scheduler, timeout, "it accepted the connection but did not answer: no Dask "
                                            "handshake before the deadline")
        sock.settimeout(left)
        try:
            b = sock.recv(min(n - len(buf), 1 << 16))
        except TimeoutError:
            continue
        except OSError as exc:
            raise _fail(scheduler, timeout, f"the connection failed during the handshake: "
                                            f"{exc.strerror or type(exc).__name__}") from None
        if not b:
            raise _fail(scheduler, timeout, "it closed the connection during the handshake: not a Dask "
                                            "scheduler")
        buf += b
    return bytes(buf)


def _probe(scheduler: str, addr: str, timeout: float, deadline: float | None = None) -> None:
    """A plain TCP connection to a tcp:// scheduler first, and its handshake read within the deadline:
    a wrong address, a closed port, a silent or a junk-sending listener fail with a clear message and
    leave no half-made Client behind."""
    from distributed.comm import parse_address, parse_host_port

    deadline = time.monotonic() + timeout if deadline is None else deadline
    try:
        scheme, loc = parse_address(addr)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"scheduler = {scheduler!r}: not a valid address ({exc}); "
                          "e.g. tcp://host:8786") from None
    if scheme == "inproc":              # a scheduler in this process (distributed's tests): no network
        from distributed.comm.inproc import global_manager

        try:
            listener = global_manager.get_listener_for(loc)
        except (ValueError, TypeError):
            listener = None
        if listener is None:             # refused before a Client exists: none to time out later
            raise ConfigError(f"scheduler = {scheduler!r}: no scheduler listens at this in-process address "
                              "(inproc:// reaches a scheduler started in this same Python process only; "
                              "from the command line use tcp://host:8786)")
        return
    if scheme not in ("tcp", "tls"):
        raise ConfigError(f"scheduler = {scheduler!r}: not a valid address: the protocol must be tcp:// "
                          "or tls://, e.g. tcp://host:8786")
    if not host or not isinstance(port, int) or not 0 < port < 65536:
        raise ConfigError(f"scheduler = {scheduler!r}: not a valid address (host and a port in "
                          "1 .. 65535); e.g. tcp://host:8786")
    try:
        sock = socket.create_connection((host, port), timeout=max(0.01, deadline - time.monotonic()))
    except (OSError, OverflowError) as exc:
        why = getattr(exc, "strerror", None) or type(exc).__name__
        raise _fail(scheduler, timeout, why) from None
    try:
        if scheme != "tcp":
            return                      # TLS speaks first with its own handshake: distributed's part
        (total,) = struct.unpack("<Q", _read_exact(sock, 8, deadline, scheduler, timeout))
        if not 16 <= total <= MAX_HANDSHAKE_BYTES:
            raise _fail(scheduler, timeout, f"it answered with something that is not a Dask handshake "
                                            f"(a frame of {total} bytes)")
        body = _read_exact(sock, min(total, 4096), deadline, scheduler, timeout)
        (nframes,) = struct.unpack("<Q", body[:8])
        if not 1 <= nframes <= 64 or len(body) < 8 * (nframes + 1):
            raise _fail(scheduler, timeout, "it answered with something that is not a Dask handshake "
                                            f"({nframes} frames)")
    finally:
        sock.close()
