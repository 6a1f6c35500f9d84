"""Which failures are a user's to fix (a bad input file or setting, an unusable output folder) and how
the command line words them.

:class:`UserError` (a ``ValueError``) is the class of input errors; its message names the file
or setting, what is wrong and what to do. The rest of moldfiber raises ``ValueError`` with such
a message for a bad input, so every ``ValueError`` counts as expected, and so do
``FileNotFoundError``, the file-system errors of :data:`EXPECTED_OS_ERRORS` and a full disk
(``OSError`` with ``errno.ENOSPC`` or ``EDQUOT``). ``RuntimeError`` is what a solver raises when
it cannot go on with the given settings (a failed sweep task, an RVE that does not pack, a step
that overflows); its message says what to change. Anything else is a bug.
"""

import errno

__all__ = ["UserError", "MeshScriptError", "EXPECTED_OS_ERRORS", "is_expected", "user_message",
           "check_input_file", "check_output_folder"]


class UserError(ValueError):
    """A bad input: the message names the file or setting, what is wrong and what to do."""


class MeshScriptError(UserError):
    """A gmsh-API mesh script that cannot be run with the given parameters (names the file)."""


#: File-system errors that come from a path the user gave.
EXPECTED_OS_ERRORS = (FileNotFoundError, PermissionError, FileExistsError, IsADirectoryError,
                      NotADirectoryError)

_FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))


def is_expected(exc: BaseException) -> bool:
    """Whether ``exc`` is a failure the user can fix (module notes), not a bug."""
    if isinstance(exc, (ValueError, RuntimeError, *EXPECTED_OS_ERRORS)):
        return True
    return isinstance(exc, OSError) and exc.errno in _FULL + (errno.EROFS,)


def _is_within(filename, folder) -> bool:
    from pathlib import Path

    try:
        f, d = Path(filename).absolute(), Path(folder).absolute()
    except (TypeError, ValueError):
        return False
    return f == d or d in f.parents or f in d.parents


def user_message(exc: BaseException, *, out=None) -> str:
    """One line for an expected failure: ``<file/setting>: <what> — <what to do>``.

    ``out`` is the command's output folder: a file-system error on it or inside it names it as such.
    """
    if not isinstance(exc, OSError) or isinstance(exc, UserError) or exc.filename is None and \
            exc.errno not in _FULL:
        return " ".join(str(exc).split()) or type(exc).__name__
    name = exc.filename
    where = f"output folder {out}" if out is not None and name is not None and _is_within(name, out) else \
        (f"{name}" if name is not None else "output")
    if exc.errno in _FULL:
        return f"{where}: the disk is full (no space left while writing) — free space or choose a folder on " \
               "another disk, then run again"
    inner = "" if where.endswith(str(name)) else f" for {name}"
    if isinstance(exc, PermissionError) or exc.errno == errno.EROFS:
        return f"{where}: permission denied{inner} — choose a folder you can write to"
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        return f"{where}: {name} is a file, not a folder — give a folder (a new one or one of earlier results)"
    if isinstance(exc, IsADirectoryError):
        return f"{name} is a folder — give a file"
    if isinstance(exc, FileNotFoundError):
        return f"{name} does not exist — check the path"
    return f"{where}: {exc.strerror or exc}"


def check_input_file(path, kind: str, suffix: str = ".toml"):
    """Raise :class:`UserError` if ``path`` is a folder (``FileNotFoundError`` if it is missing)."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise UserError(f"{kind} {p} is a folder; give a {suffix} file")
    if not p.exists():
        raise FileNotFoundError(f"{kind} {p} does not exist")


def check_output_folder(path):
    """Raise :class:`UserError` if the output folder ``path`` (or a parent of it) is a file, or if it
    cannot be written (the folder, or the nearest existing parent that it would be made in)."""
    import tempfile
    from pathlib import Path

    p = Path(path)
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                raise UserError(f"output folder {p}: {q} is a file, not a folder — give a folder "
                                "(a new one or one of earlier results)")
            try:   # a folder made and removed at once: the one test that also sees read-only mounts
                tempfile.TemporaryDirectory(dir=q, prefix=".moldfiber-check-").cleanup()
            except OSError as exc:
                what = "" if q == p else f" (it would be made in {q})"
                why = "the disk is full" if exc.errno in _FULL else "permission denied"
                raise UserError(f"output folder {p}: {why}{what} — choose a folder you can write to") from exc
            return
