"""Keep docstring formatting warnings of the API reference from failing a ``-W`` build.

The API pages render docstrings of code under active development; an ordinary
formatting slip there (an rst indentation error, an ambiguous cross-reference)
should not break the documentation build. This filter drops warnings whose
location is a docstring or the generated API page, and lets every other warning
through, so the hand-written pages stay held to ``-W``. Set
``MOLDFIBER_DOCS_STRICT=1`` to keep the docstring warnings too.
"""

import logging
import os

from sphinx.util import logging as sphinx_logging

#: documents whose every warning comes from docstrings
API_DOCNAMES = ("_generated/api",)


def _where(record):
    loc = getattr(record, "location", None)
    if loc is None:
        return ""
    if isinstance(loc, tuple):
        return ":".join(str(x) for x in loc if x is not None)
    if isinstance(loc, str):
        return loc
    return str(getattr(loc, "source", "") or "")  # a docutils node


class DocstringWarningFilter(logging.Filter):
    def filter(self, record):
        where = _where(record)
        if "docstring of" in where or any(d in where for d in API_DOCNAMES):
            return False
        return True


def setup(app):
    if os.environ.get("MOLDFIBER_DOCS_STRICT", "") in ("", "0"):
        for handler in logging.getLogger(sphinx_logging.NAMESPACE).handlers:
            if isinstance(handler, sphinx_logging.WarningStreamHandler):
                handler.filters.insert(0, DocstringWarningFilter())
    return {"parallel_read_safe": True, "version": "1"}
