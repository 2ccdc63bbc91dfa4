"""The command line run in the test's own process (``cranectl.cli.main``), for the tests
of what a command says, refuses and writes; the tests of the process itself (signals,
a killed child, exit by a closed pipe, ``python -m``) start one. A new interpreter per
call costs its imports and the loading (or, before the cache holds them, the compiling)
of the kernels every time."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout

from cranectl.cli import main


def cli(*args) -> tuple[int, str, str]:
    """``cranectl ARGS``: (exit status, stdout, stderr). An exception that escapes the
    command (what would be a traceback) is raised here."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as e:  # argparse: --help, and a usage error (status 2)
            if e.code is None or isinstance(e.code, int):
                code = e.code or 0
            else:  # as the interpreter does with a message
                print(e.code, file=err)
                code = 1
    return code, out.getvalue(), err.getvalue()
