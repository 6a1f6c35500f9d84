"""The output folder of a case run: a marker (``run.json``) that says which case wrote it.

A run writes ``run.json`` into its folder last: the case file, a SHA-256 hash
of its content and the files the run wrote. A later run into a folder that
holds a marker is refused (stale frames of the earlier run would mix with the
new ones) unless ``overwrite`` is set; then the files the earlier run wrote are
removed first, and nothing else in the folder is touched.
"""

import hashlib
import json
from pathlib import Path

__all__ = ["MARKER", "prepare", "finish"]

MARKER = "run.json"


def _hash(path):
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _files(out):
    return {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}


def prepare(out, case_path, *, overwrite=False):
    """Make ``out`` ready for a run of ``case_path``; return the files already in it (before the run).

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
            raise ValueError(f"output folder {out} holds {what}; choose another folder or pass --overwrite "
                             "(overwrite=True) to replace them")
        for name in prev.get("files", []):
            p = out / name
            if p.is_file():
                p.unlink()
        marker.unlink()
        for d in sorted((p for p in out.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
            if not any(d.iterdir()):
                d.rmdir()
    out.mkdir(parents=True, exist_ok=True)
    return _files(out)


def finish(out, case_path, before, *, version):
    """Write the marker of a finished run into ``out``: case, its hash, the files the run wrote."""
    out = Path(out)
    files = sorted(_files(out) - set(before) - {MARKER})
    (out / MARKER).write_text(json.dumps({"case": str(case_path), "case_sha256": _hash(case_path),
                                          "moldfiber": version, "files": files}, indent=1))
