"""Files of a result folder that are never seen half-written, and the status a run leaves in its folder.

:func:`atomic_write_text` and :func:`atomic_target` write to a temporary file
beside the target and move it into place with ``os.replace`` only when the
write succeeded: a full disk or a killed process leaves the earlier file (or
none) under the target name, never a truncated one.

A run folder holds ``run.json`` and ``summary.json`` with a ``status``:
``running`` (written when the run starts, so a killed run leaves it),
``complete`` or ``failed`` (with ``error``). :func:`require_complete` is the
check of every reader of results (``moldfiber compare``).
"""

import contextlib
import json
import os
from pathlib import Path

__all__ = ["MARKER", "SUMMARY", "STATUSES", "atomic_write_text", "atomic_target", "read_status", "require_complete"]

#: The marker of a run folder (:mod:`moldfiber.pipeline.run_folder`).
MARKER = "run.json"
#: The summary of a run.
SUMMARY = "summary.json"
#: The values of ``status``.
STATUSES = ("running", "complete", "failed")
_TMP = ".tmp-"


def _tmp_name(path):
    # keeps the suffix, so that writers choosing the format by it (matplotlib) still do
    return path.with_name(f".{path.stem}{_TMP}{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def atomic_target(path):
    """Context manager yielding a temporary path beside ``path``; moved onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_text(path, text, encoding="utf-8"):
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``; return ``path``."""
    path = Path(path)
    with atomic_target(path) as tmp:
        with open(tmp, "w", encoding=encoding) as fh:
            fh.write(text)   # no fsync: this guards against a killed process and a full disk, not a power cut
    return path


def _load(path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_status(folder):
    """``(status, error)`` of a run folder: from ``run.json``, else ``summary.json``; ``(None, None)`` for
    a folder that records no status (written by hand or by an older version)."""
    folder = Path(folder)
    for name in (MARKER, SUMMARY):
        d = _load(folder / name)
        if not isinstance(d, dict):
            continue
        status = d.get("status")
        if status is None and "complete" in d:   # a marker of an older version
            status = "complete" if d["complete"] else "running"
        if status is not None:
            return status, d.get("error")
    return None, None


def require_complete(folder, what="result folder"):
    """Raise ``ValueError`` (one line naming the folder) unless its run ended ``complete`` (or it records no
    status)."""
    status, error = read_status(folder)
    if status in (None, "complete"):
        return
    if status == "failed":
        why = f"its run failed ({error})" if error else "its run failed"
    elif status == "running":
        why = "its run has not ended (still running, or killed before it ended)"
    else:
        why = f"its status is {status!r}"
    raise ValueError(f"{what} {folder} is not complete: {why}; its files are not results. Run the case "
                     "again (--overwrite replaces them)")
