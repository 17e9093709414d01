"""The ``passage`` command run in the test's own process, for the usage errors the command line answers at once.

`passage.cli.main` is what the console script and ``python -m passage`` run,
less the process's exit: it parses the arguments, runs the command and turns
every `PassageError` into one line and status 2. A bad input is refused
before any planning, so running it in a fresh process costs the imports (2 s
of CPU, 5-10 s at load 5) and tells nothing more. Each test file that checks
bad inputs this way keeps one case in a real process, where the exit status
is the process's own.
"""

from __future__ import annotations

import contextlib
import io
import subprocess

from passage.cli import main


def passage_main(*args: str) -> subprocess.CompletedProcess[str]:
    """``passage ARGS`` through `passage.cli.main`: its status and what it printed, as a finished process has them."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(["passage", *args], code, out.getvalue(), err.getvalue())
