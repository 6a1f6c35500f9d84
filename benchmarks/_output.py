"""Where the benchmark scripts write: ``--out DIR``, by default ``out/benchmarks/<name>`` under the
current folder (never into the repository's inputs), and a copy of what they print.

The scripts import this module by name: ``python benchmarks/<script>.py`` puts the script's own
folder first on the module path, so no path edits are needed.
"""

import contextlib
import sys
from pathlib import Path


def add_out(ap, name):
    """Add ``--out DIR`` (default ``out/benchmarks/<name>``) to the argparse parser ``ap``."""
    default = Path("out") / "benchmarks" / name
    ap.add_argument("--out", type=Path, default=default, help=f"output folder (default {default})")


class _Tee:
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self):
        for s in self.streams:
            s.flush()


@contextlib.contextmanager
def tee(out_dir, filename):
    """Print to the console and into ``out_dir/filename`` (created with its folder)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / filename
    with path.open("w") as fh, contextlib.redirect_stdout(_Tee(sys.stdout, fh)):
        yield path
    print(f"wrote {path}")
