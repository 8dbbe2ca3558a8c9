"""The compiler runs in a process group of its own: a timeout or an interrupt stops it and every
process it started (issue 22: SIGINT to `castor build` left the C++ compiler running)."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from castor.native.toolchain import CompileError, run_compiler
from helpers import default_sigint

# a "compiler" that starts a grandchild (as gcc starts cc1plus), says its pid and waits
FAKE = ["sh", "-c", "sleep 60 & echo $! > grandchild.pid; wait"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for this purpose; /proc says which
    status = pathlib.Path(f"/proc/{pid}/status")
    return not (status.exists() and "State:\tZ" in status.read_text())


def _dies(pid: int, within: float = 5.0) -> bool:
    """Whether pid is dead within ``within`` s: a SIGKILLed process still needs the CPU to exit, which a
    loaded machine (2 cores, xdist workers) may not give it in a fixed 0.2 s; its own sleep is 60 s."""
    deadline = time.monotonic() + within
    while _alive(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def _grandchild(folder: pathlib.Path, wait: float = 10.0) -> int:
    path = folder / "grandchild.pid"
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().strip():
            return int(path.read_text())
        time.sleep(0.02)
    raise AssertionError("the fake compiler never started its grandchild")


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="process groups are POSIX")
def test_a_timeout_kills_the_compiler_and_what_it_started(tmp_path):
    with pytest.raises(CompileError, match="took more than 1 s: stopped"):
        run_compiler(FAKE, tmp_path / "out.so", tmp_path, "a fake library", timeout=1.0)
    pid = _grandchild(tmp_path)
    assert _dies(pid), "the compiler's child outlived the timeout"
    assert not list(tmp_path.glob(".compile-*")), "the temporary folder was left behind"


@pytest.mark.skipif(sys.platform == "win32", reason="process groups are POSIX")
def test_an_interrupt_kills_the_compiler_and_what_it_started(tmp_path):
    script = textwrap.dedent(f"""
        import pathlib, sys
        from castor.native.toolchain import run_compiler
        try:
            run_compiler({FAKE!r}, pathlib.Path({str(tmp_path / 'out.so')!r}), pathlib.Path({str(tmp_path)!r}),
                         "a fake library", timeout=120)
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], preexec_fn=default_sigint)   # also under nohup
    pid = _grandchild(tmp_path)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 130
    assert _dies(pid), "the compiler's child outlived the interrupt"
