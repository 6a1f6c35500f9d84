"""The output folder of a case run: a marker (``run.json``) that says which case wrote it.

A run writes ``run.json`` into its folder first (the case file, a SHA-256 hash
of its content, the files that were there before) and again at its end (with
the files the run wrote). A later run into a folder that holds a marker, of a
finished or an unfinished run, is refused (stale frames of the earlier run
would mix with the new ones) unless ``overwrite`` is set; then the files the
earlier run wrote are removed first, and nothing else in the folder is touched.
"""

import hashlib
import json
from pathlib import Path

__all__ = ["MARKER", "prepare", "finish", "abandon"]

MARKER = "run.json"


def _hash(path):
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def _files(out):
    return {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()} - {MARKER}


def _write(out, case_path, *, version, **fields):
    (out / MARKER).write_text(json.dumps({"case": str(case_path), "case_sha256": _hash(case_path),
                                          "moldfiber": version, **fields}, indent=1))


def prepare(out, case_path, *, version, overwrite=False):
    """Make ``out`` ready for a run of ``case_path`` and mark it; return the files already in it.

    Raises ``ValueError`` naming the folder when it holds an earlier run and ``overwrite`` is false.
    """
    out = Path(out)
    marker = out / MARKER
    if marker.exists():
        try:
            prev = json.loads(marker.read_text())
        except ValueError:
            prev = {}
        same = prev.get("case_sha256") is not None and prev.get("case_sha256") == _hash(case_path)
        if not overwrite:
            what = "an earlier run of this case" if same else f"the results of case {prev.get('case', '?')}"
            if not prev.get("complete", False):
                what = "an unfinished run of " + ("this case" if same else f"case {prev.get('case', '?')}")
            raise ValueError(f"output folder {out} holds {what}; choose another folder or pass --overwrite "
                             "(overwrite=True) to replace them")
        if prev.get("complete", False):
            written = prev.get("files", [])
        else:   # an unfinished run: everything that was not there before it
            written = sorted(_files(out) - set(prev.get("before", [])))
        for name in written:
            p = out / name
            if p.is_file():
                p.unlink()
        marker.unlink()
        for d in sorted((p for p in out.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
            if not any(d.iterdir()):
                d.rmdir()
    out.mkdir(parents=True, exist_ok=True)
    before = _files(out)
    _write(out, case_path, version=version, complete=False, before=sorted(before))
    return before


def finish(out, case_path, before, *, version):
    """Mark ``out`` as holding the finished run of ``case_path``, with the files the run wrote."""
    out = Path(out)
    _write(out, case_path, version=version, complete=True, files=sorted(_files(out) - set(before)))


def abandon(out, before):
    """After a failed run: remove the marker if the run wrote nothing, else keep it (unfinished)."""
    out = Path(out)
    if not (_files(out) - set(before)):
        (out / MARKER).unlink(missing_ok=True)
