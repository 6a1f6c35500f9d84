"""The output folder of a run: a lock, a marker (``run.json``) with the run's status, and what it wrote.

A run (:func:`prepare`) first takes the folder's lock ``run.lock``, a file
created exclusively (``O_EXCL``) that holds the pid, the host and the start
time: a second run into the same folder is refused with one line naming the
folder and the run that holds it. A lock whose process is no longer alive (a
killed run) is reported, and broken with ``overwrite``.

Under the lock the run writes ``run.json`` (the source file, a SHA-256 hash
of its content, the files that were there before it) with ``status =
"running"`` and, for a case run, a ``summary.json`` saying the same; a killed
run leaves both so. A folder whose marker names an earlier run (finished or
not) is refused unless ``overwrite`` is set; then the marker is rewritten as
the new, running one *before* the earlier run's files are removed, so a kill
at any instant leaves either the earlier complete run or a folder marked
``running``, never a mix presented as complete. Files that are not the
earlier run's are kept.

Every result file is written through a temporary file moved into place
(:mod:`moldfiber.io.run_files`), ``summary.json`` last: a full disk or a kill
never leaves a truncated file under a result's name. At the end
(:meth:`Run.finish`) the marker says ``complete`` with the files the run
wrote; after an error (:meth:`Run.fail`) ``failed`` with the error, in
``run.json`` and ``summary.json`` (or, when the run wrote nothing, no marker:
the folder is free again). The lock is released in both cases.
"""

import contextlib
import datetime
import hashlib
import json
import logging
import os
import socket
from pathlib import Path

from moldfiber.io.run_files import MARKER, SUMMARY, atomic_write_text, read_status

__all__ = ["MARKER", "LOCK", "Run", "prepare", "hold"]

logger = logging.getLogger(__name__)

LOCK = "run.lock"
_OWN = {MARKER, LOCK}


def _hash(path):
    if isinstance(path, dict):   # a case given as a mapping
        return hashlib.sha256(json.dumps(path, sort_keys=True, default=str).encode()).hexdigest()
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def _name(source):
    return "case dict" if isinstance(source, dict) else str(source)


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _files(out):
    return {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()} - _OWN


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's process
        return True
    return True


def _holder(lock):
    try:
        return json.loads(lock.read_text())
    except (OSError, ValueError):
        return {}


def _describe(h):
    return f"pid {h.get('pid', '?')} on host {h.get('host', '?')}, started {h.get('started', '?')}"


def _take_lock(out, overwrite):
    lock = out / LOCK
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": _now()}
    for attempt in range(2):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            h = _holder(lock)
            local = h.get("host") == me["host"] and isinstance(h.get("pid"), int)
            if not h or not local or _alive(h["pid"]):
                where = "" if local or not h else " (another host: its process cannot be checked; if it has " \
                                                  f"ended, remove {lock})"
                raise ValueError(f"output folder {out} is in use by another run ({_describe(h)}){where}; wait "
                                 "for it to end or choose another folder")
            if not overwrite or attempt:
                raise ValueError(f"output folder {out} holds an unfinished run ({_describe(h)}, no longer running: "
                                 "killed?); choose another folder or pass --overwrite (overwrite=True) to break "
                                 "its lock and replace its files")
            logger.warning("output folder %s: breaking the stale lock of %s", out, _describe(h))
            with contextlib.suppress(FileNotFoundError):
                if _holder(lock) == h:   # not a lock another run has just taken
                    lock.unlink()
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(me))
        return me
    raise AssertionError("unreachable")


class Run:
    """A run that holds its folder (:func:`prepare`); end it with :meth:`finish` or :meth:`fail`."""

    def __init__(self, out, source, before, *, version, kind, summary, lock):
        self.out, self.source, self.before = out, source, before
        self.version, self.kind, self.summary, self.lock = version, kind, summary, lock

    def _marker(self, status, **fields):
        atomic_write_text(self.out / MARKER, json.dumps(
            {"status": status, "complete": status == "complete", "kind": self.kind, "case": _name(self.source),
             "case_sha256": _hash(self.source), "moldfiber": self.version, "pid": self.lock["pid"],
             "host": self.lock["host"], "started": self.lock["started"], **fields}, indent=1))

    def _summary_stub(self, status, **fields):
        if self.summary:
            atomic_write_text(self.out / SUMMARY, json.dumps(
                {"status": status, "case": _name(self.source), "started": self.lock["started"], **fields}, indent=1))

    def _release(self):
        lock = self.out / LOCK
        with contextlib.suppress(OSError):
            if _holder(lock).get("pid") == self.lock["pid"]:
                lock.unlink()

    def written(self):
        """The files this run wrote (besides its marker and lock)."""
        return sorted(_files(self.out) - set(self.before))

    def finish(self):
        """Mark the folder as holding this run, ``complete``, with the files it wrote; release the lock."""
        try:
            self._marker("complete", files=self.written(), finished=_now())
        finally:   # a marker that could not be written still says running
            self._release()

    def fail(self, exc):
        """Mark the folder ``failed`` with the error (no marker if the run wrote nothing); release the lock.

        Errors while marking (a full disk) are logged: the marker then still says ``running``.
        """
        error = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}"
        try:
            files = [f for f in self.written() if not (self.summary and f == SUMMARY)]
            if not files:
                if self.summary:
                    (self.out / SUMMARY).unlink(missing_ok=True)
                (self.out / MARKER).unlink(missing_ok=True)
            else:
                self._summary_stub("failed", error=error)
                self._marker("failed", error=error, files=self.written(), before=self.before, finished=_now())
        except OSError as e:
            logger.error("output folder %s: could not mark the run as failed (%s); its marker says running",
                         self.out, e)
        finally:
            self._release()

    @contextlib.contextmanager
    def guard(self):
        """Context manager: :meth:`fail` on any exception (re-raised), :meth:`finish` otherwise."""
        try:
            yield self
        except BaseException as exc:
            self.fail(exc)
            raise
        self.finish()


def _remove(out, names):
    for name in names:
        p = out / name
        if p.is_file():
            p.unlink()
    for d in sorted((p for p in out.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        if not any(d.iterdir()):
            d.rmdir()


def prepare(out, source, *, version, overwrite=False, kind="case", summary=False) -> Run:
    """Take the folder ``out`` for a run of ``source`` (file path or mapping): lock, check, mark it ``running``.

    ``kind`` names the source in messages (``case``, ``DEM case``, ...); ``summary``: also write a
    ``summary.json`` saying ``running``. Raises ``ValueError`` naming the folder when another run
    holds it, or when it holds an earlier run and ``overwrite`` is false.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lock = _take_lock(out, overwrite)
    try:
        marker = out / MARKER
        written = []
        if marker.exists():
            try:
                prev = json.loads(marker.read_text())
            except ValueError:
                prev = {}
            status, error = read_status(out)
            same = prev.get("case_sha256") is not None and prev.get("case_sha256") == _hash(source)
            if not overwrite:
                what = f"an earlier run of this {kind}" if same else f"the results of {kind} {prev.get('case', '?')}"
                if status != "complete":
                    what = ("an unfinished run of " + (f"this {kind}" if same else f"{kind} {prev.get('case', '?')}")
                            + (f" (it failed: {error})" if status == "failed" and error else ""))
                raise ValueError(f"output folder {out} holds {what}; choose another folder or pass --overwrite "
                                 "(overwrite=True) to replace them")
            if status == "complete":
                written = prev.get("files", [])
            else:   # an unfinished run: everything that was not there before it
                written = sorted(_files(out) - set(prev.get("before", [])))
        before = sorted(_files(out) - set(written))
        run = Run(out, source, before, version=version, kind=kind, summary=summary, lock=lock)
        run._marker("running", before=before)   # first: from here on the folder is marked as this run's
        _remove(out, written)
        run._summary_stub("running")
        return run
    except BaseException:
        with contextlib.suppress(OSError):
            (out / LOCK).unlink()
        raise



@contextlib.contextmanager
def hold(folder):
    """Context manager: hold the lock of ``folder`` for a process that is no single run (a sweep of run
    folders below it). A lock of a live process is refused (``ValueError`` naming the folder and the
    process); the stale lock of a killed one is broken. Yields the lock's holder record."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    me = _take_lock(out, True)
    try:
        yield me
    finally:
        with contextlib.suppress(OSError):
            if _holder(out / LOCK).get("pid") == me["pid"]:
                (out / LOCK).unlink()
