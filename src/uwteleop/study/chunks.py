"""Chunks and resume: one chunk is a run of consecutive runs, executed as one kind of member
(:mod:`uwteleop.study.members`: one batched-engine call for 1-DOF runs, one compiled call per run for
n-DOF runs), in this process or on a Dask worker; a study with an output folder keeps each finished
chunk there (``chunks/chunk_NNNNNN.npz``, tagged with the study's fingerprint and a SHA-256 checksum
of its arrays) so that an interrupted study resumes.  Resume trusts nothing: a chunk that is missing,
empty, truncated, edited (checksum or manifest hash differs), of another study or version, or not
written by this tool is reported in one line and computed again."""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..config.kinds import config_class
from ..errors import ConfigError
from ..config.base import read_limited
from ..io.files import _folder_of, atomic_write_bytes, make_dir, prepare_out_dir, read_in_folder
from .keys import config_for
from .members import run_members

if TYPE_CHECKING:                  # specs imports chunks: the annotation only
    from .specs import StudySpec

__all__ = ["CHUNK_FORMAT", "chunk_task", "run_chunk", "save_chunk", "load_chunk", "check_chunk",
           "prepare_study_dir", "STUDY_FILES"]

CHUNK_FORMAT = 3            # 2: a checksum of the arrays in the metadata; 3: the logs' signal names

# the files a study command writes at the top of its folder (besides chunks/ and the figures)
STUDY_FILES = ("study.json", "study.nc", "partial.nc", "runs.csv", "summary.md", "failures.json")
_RESULT_KEYS = ("diverged", "divergence_t", "divergence_signal", "divergence_value", "n_logged",
                "log_runs")


def _checksum(arrays: dict) -> str:
    """SHA-256 of named arrays: names, dtypes, shapes and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def chunk_task(spec: StudySpec, index: int, start: int, stop: int, log: set[int]) -> dict:
    """The picklable task of chunk ``index``: runs ``start .. stop-1``, the base, their parameters, the
    runs (relative to ``start``) whose trajectories to keep."""
    return dict(index=index, start=start, stop=stop, base=spec.base.to_dict(), scenario=spec.scenario,
                family=spec.family, params={k: v[start:stop] for k, v in spec.params.items()},
                log=sorted(i - start for i in log if start <= i < stop))


def _worker_threads() -> int | None:
    """Threads of the Dask worker this runs on (None outside a worker)."""
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):
        return None
    state = getattr(w, "state", None)
    return int(getattr(state, "nthreads", None) or getattr(w, "nthreads", 1) or 1)


def run_chunk(task: dict, threads: int | str | None = None) -> dict:
    """Run one chunk (a dict made by the study); returns plain arrays (picklable, for Dask).

    ``threads``: numba threads for the batch (None: all; ``"worker"``: the Dask worker's threads).
    """
    if threads == "worker":
        threads = _worker_threads()
    family = task.get("family", "1dof")
    base = config_class(family).from_dict(task["base"])
    n = task["stop"] - task["start"]
    keys = list(task["params"])
    cfgs = [config_for(base, {k: task["params"][k][i] for k in keys}) for i in range(n)]
    res = run_members(family, cfgs, [task["scenario"]] * n, task["log"], threads=threads)
    out = dict(index=task["index"], start=task["start"], stop=task["stop"],
               metrics={k: v for k, v in res["metrics"].items()},
               diverged=res["diverged"], divergence_t=res["divergence_t"],
               divergence_signal=np.asarray(res["divergence_signal"], dtype=str),
               divergence_value=res["divergence_value"], n_logged=res["n_logged"],
               log_runs=np.array([task["start"] + i for i in sorted(res["logs"])], dtype=np.int64))
    logs = res["logs"]
    if logs:
        rows = max(v.shape[0] for v in logs.values())
        width = len(res["log_names"])
        arr = np.full((len(logs), rows, width), np.nan)
        for j, i in enumerate(sorted(logs)):
            arr[j, :logs[i].shape[0]] = logs[i]
        out["logs"] = arr
        out["log_signals"] = np.asarray(res["log_names"], dtype=str)
    return out


def save_chunk(path: Path, result: dict, fingerprint: str) -> None:
    """Keep a chunk's result on disk (NPZ, atomically), tagged with the study's fingerprint and the
    checksum of its arrays."""
    flat = {f"metric__{k}": np.asarray(v) for k, v in result["metrics"].items()}
    for k in _RESULT_KEYS:
        flat[k] = np.asarray(result[k])
    if "logs" in result:
        flat["logs"] = np.asarray(result["logs"])
        flat["log_signals"] = np.asarray(result["log_signals"], dtype=str)
    meta = dict(index=result["index"], start=result["start"], stop=result["stop"],
                fingerprint=fingerprint, format=CHUNK_FORMAT, checksum=_checksum(flat))
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **flat)
    atomic_write_bytes(path, buf.getvalue())


def check_chunk(path: Path, fingerprint: str, task: dict) -> tuple[dict | None, str]:
    """The chunk at ``path`` if it is whole and belongs to this study and ``task``, else
    ``(None, reason)``; a missing file is ``(None, "")``.  Nothing in the file is trusted: its size, its
    manifest hash (when the folder is held), its format, fingerprint, runs, checksum and array lengths
    are all checked, and any error reading it is a reason, not an exception."""
    if not os.path.lexists(path):
        return None, ""
    folder = _folder_of(Path(path))
    if folder is not None:
        entry = folder.files.get(folder.rel(Path(path)))
        if entry is None:
            return None, "not written by this tool (not in the folder's manifest)"
        if folder.sha256(folder.rel(Path(path))) != entry["sha256"]:    # no link followed
            return None, "changed since it was written (its hash differs from the manifest's)"
    try:
        data = (read_in_folder(path, "chunk", 1 << 40)[0] if folder is not None
                else read_limited(path, "chunk", 1 << 40, error=ValueError))
        if not data:
            return None, "empty"
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict):
                return None, "no metadata"
            if meta.get("format") != CHUNK_FORMAT:
                return None, f"chunk format {meta.get('format')!r}, this version writes {CHUNK_FORMAT}"
            if meta.get("fingerprint") != fingerprint:
                return None, "of another study (or another uwteleop version)"
            if (meta.get("index"), meta.get("start"), meta.get("stop")) != (task["index"], task["start"],
                                                                             task["stop"]):
                return None, "holds other runs than this chunk's"
            flat = {k: z[k] for k in z.files if k != "meta"}
    except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, zlib.error, ...: a bad chunk
        return None, f"unreadable ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
    if _checksum(flat) != meta.get("checksum"):
        return None, "its arrays do not match its checksum (edited or corrupt)"
    n = task["stop"] - task["start"]
    missing = [k for k in _RESULT_KEYS if k not in flat]
    if missing:
        return None, f"no {', '.join(missing)}"
    bad = [k for k, v in flat.items() if k not in ("logs", "log_runs", "log_signals") and v.shape != (n,)]
    if bad:
        return None, f"{bad[0]} has shape {flat[bad[0]].shape}, the chunk has {n} runs"
    out = dict(index=meta["index"], start=meta["start"], stop=meta["stop"],
               metrics={k[8:]: v for k, v in flat.items() if k.startswith("metric__")})
    for k in _RESULT_KEYS:
        out[k] = flat[k]
    if "logs" in flat:
        if "log_signals" not in flat or flat["log_signals"].shape != (flat["logs"].shape[-1],):
            return None, "its logs have no (or the wrong number of) signal names"
        out["logs"], out["log_signals"] = flat["logs"], flat["log_signals"]
    return out, ""


def load_chunk(path: Path, fingerprint: str) -> dict | None:
    """A chunk saved by :func:`save_chunk` for the study of this ``fingerprint``; None if absent,
    unreadable, corrupt or of another study (:func:`check_chunk` says why)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
        task = dict(index=meta["index"], start=meta["start"], stop=meta["stop"])
    except Exception:  # noqa: BLE001 - any unreadable file is no chunk
        return None
    return check_chunk(Path(path), fingerprint, task)[0]


def _same_study(out: Path, fingerprint: str) -> bool:
    try:
        doc = json.loads(read_limited(out / "study.json", "study.json", 1 << 20, error=ValueError))
        return isinstance(doc, dict) and doc.get("fingerprint") == fingerprint
    except (ValueError, UnicodeDecodeError):
        return False


def prepare_study_dir(out: Path, fingerprint: str, resume: bool, force: bool, chunks=()) -> Path:
    """The study's output folder, by the one output-folder policy
    (:func:`uwteleop.io.files.prepare_out_dir`: locked, with a manifest); ``resume`` accepts a folder
    only if it holds the same study (its ``study.json`` has this ``fingerprint``); ``force`` without it
    starts the study again, deleting what an earlier study command wrote there (the files its manifest
    lists, unchanged); every other file is left alone.  ``chunks``: the chunk files the study will
    write (relative names), refused up front if a user's file is there and the study starts anew."""
    out = Path(out)
    same = (out / "study.json").exists() and _same_study(out, fingerprint)
    holds_files = out.is_dir() and any(p.name not in (".uwteleop.lock", ".uwteleop-manifest.json")
                                       for p in out.iterdir())
    if holds_files and resume and not same and not force:
        raise ConfigError(f"cannot resume in {str(out)!r}: it holds a different study (or none); "
                          "use another folder, or force to start again")
    keep = resume and same
    prepare_out_dir(out, force and not keep, resume=keep or (resume and not holds_files),
                    resumable=True, label="output folder", expected=() if keep else (*STUDY_FILES, *chunks))
    make_dir(out / "chunks", "output folder")
    return out
