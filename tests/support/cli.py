"""The `wristpilot` command run by the tests: in this process (server.cli.main on an
argv, its output captured by pytest's capsys), for what is about the command's output
and effect, or as a real subprocess, for what is about the process (its stdin, a closed
pipe, its exit status as a shell sees it). Both give a subprocess.CompletedProcess, so a
test reads returncode, stdout and stderr the same way from either."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from collections.abc import Mapping

import pytest


def run_in_process(capsys: pytest.CaptureFixture[str], *argv: str, input: str | None = None,
                   env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """`wristpilot ARGV` as main(argv): stdin reads `input`, the WRISTPILOT_* variables
    of env are set for the run only; the exit status is main's return value, or the
    code of a SystemExit (argparse's usage errors)."""
    from server.cli import main

    capsys.readouterr()  # what the test printed before is not the command's
    with pytest.MonkeyPatch.context() as patch:
        for name, value in (env or {}).items():
            patch.setenv(name, value)
        if input is not None:
            patch.setattr(sys, "stdin", io.StringIO(input))
        try:
            code = main(list(argv))
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None
                                                                   else 1)
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(["wristpilot", *argv], code, out, err)


def run_process(*argv: str, input: str | None = None, env: Mapping[str, str] | None = None,
                timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """`wristpilot ARGV` as a real subprocess (`python -m server.cli`)."""
    return subprocess.run([sys.executable, "-m", "server.cli", *argv], input=input,
                          capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})
