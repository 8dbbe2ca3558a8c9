"""Ctrl-C: a command ends with 'castor: interrupted' on its own line and exit status 130, leaves no
file (complete or partial), and an interrupt never becomes an FMU status or a data point.

pythonfmu turns a KeyboardInterrupt raised inside the slave (which runs in the host's interpreter)
into fmi2Fatal; before the harness deferred SIGINT during FMI calls, an interrupted serial fit sweep
ran on to the end with rc 0 in 3 of 5 tries, keeping the interrupted run as a shortened response.
The subprocess tests send SIGINT after the progress bar has counted some work, not after a delay.
They hold under an inherited ignored SIGINT (``nohup pytest &``): each child starts with SIGINT's
default action (helpers.default_sigint), and the in-process ones set Python's handler for the test.
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from castor.io.csv_files import replaced_atomically
from castor.host.runner import CastorFMU, deferred_interrupts, interrupt_pending
from helpers import default_sigint, sigint_raises

# SIGINT delivered to CLI subprocesses mid-run: slow
pytestmark = [pytest.mark.slow]

CASTOR = pathlib.Path(sys.executable).with_name("castor")


def interrupt_after(args: list[str], pattern: str, count: int, cwd: pathlib.Path) -> tuple[int, str]:
    """Run castor, send SIGINT once ``pattern``'s first group (a progress count) reaches ``count``
    on stderr; (exit status, stderr)."""
    rc, err, _, _ = interrupted(args, pattern, count, cwd)
    return rc, err


def interrupted(args: list[str], pattern: str, count: int, cwd: pathlib.Path) -> tuple[int, str, float, list[int]]:
    """interrupt_after, castor in a session of its own: (exit status, stderr, seconds from SIGINT to
    its exit, the processes of its session still alive after it: orphans)."""
    proc = subprocess.Popen([str(CASTOR), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd,
                            start_new_session=True, preexec_fn=default_sigint)
    seen = bytearray()
    regex = re.compile(pattern.encode())
    sent = 0.0
    while True:
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:
            break
        seen += chunk
        if not sent and any(int(m.group(1)) >= count for m in regex.finditer(seen)):
            proc.send_signal(signal.SIGINT)
            sent = time.monotonic()
    proc.wait(timeout=120)
    seconds = time.monotonic() - sent
    proc.stdout.close()
    proc.stderr.close()
    assert sent, f"the progress never reached {count}: {seen[-300:]!r}"
    deadline = time.monotonic() + 2.0         # a terminated worker may take a moment to be reaped
    while (left := session_processes(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc.returncode, seen.decode("utf-8", "replace"), seconds, left


def session_processes(sid: int) -> list[int]:
    """The live processes of session ``sid`` (/proc/PID/stat: the session is the 4th field after the name)."""
    pids = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.parametrize("count", [5, 40])
def test_serial_fit_sweep_aborts_with_130_and_writes_nothing(castor_fmu, tmp_path, count):
    rc, err = interrupt_after(["sweep", "--param", "sigma", "--values", "0,30,60", "--speeds", "0:40:161",
                               "--method", "fit", "--workers", "1", "--fmu", str(castor_fmu), "--out", "s.csv"],
                              r"\| *(\d+)/483", count, tmp_path)
    assert rc == 130, err[-500:]
    assert err.endswith("\ncastor: interrupted\n"), err[-200:]        # on its own line, after the bar
    assert list(tmp_path.iterdir()) == []                             # no CSV, no JSON, no temporary


@pytest.mark.parametrize("driven", [True, False], ids=["spawned-FMU-workers", "forked-in-process-workers"])
def test_parallel_fit_sweep_ends_its_workers(castor_fmu, tmp_path, driven):
    fmu = ["--fmu", str(castor_fmu)] if driven else []
    rc, err = interrupt_after(["sweep", "--param", "sigma", "--values", "0,30,60", "--speeds", "0:40:161",
                               "--method", "fit", "--workers", "2", *fmu, "--out", "s.csv"],
                              r"\| *(\d+)/483", 10, tmp_path)
    assert rc == 130 and err.endswith("\ncastor: interrupted\n"), err[-300:]
    assert list(tmp_path.iterdir()) == []


def test_simulate_aborts_with_130_and_writes_nothing(castor_fmu, tmp_path):
    """A 1e6-step run (a progress bar in steps); before, SIGINT gave 'columns have different
    lengths', a 46 MB partial CSV or rc 130, by chance."""
    rc, err = interrupt_after(["simulate", "--stop-time", "100", "--step", "1e-4", "--fmu", str(castor_fmu),
                               "--out", "run.csv"], r"\| *(\d+)/1000000", 20000, tmp_path)
    assert rc == 130 and err.endswith("\ncastor: interrupted\n"), err[-300:]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("count", [0, 300])
def test_cosim_aborts_with_130_and_writes_nothing(castor_fmu, vehicle_fmu, tmp_path, count):
    """castor cosim's bar counts communication steps (7000 for NoseGearStable at 1 ms); at 0 the
    interrupt lands while the FMUs are unpacked, instantiated and initialized."""
    from castor.cosim.systems import SYSTEMS, write_vehicle_ssp
    ssp = write_vehicle_ssp(tmp_path / "nose.ssp", SYSTEMS["NoseGearStable"], castor_fmu, vehicle_fmu)
    work = tmp_path / "run"
    work.mkdir()
    rc, err = interrupt_after(["cosim", str(ssp), "--out", "run.csv", "--plot", "run.png"], r"\| *(\d+)/7000", count,
                              work)
    assert rc == 130 and err.endswith("\ncastor: interrupted\n"), err[-300:]
    assert list(work.iterdir()) == []


@pytest.mark.parametrize("phase,total,count", [("limit cycles", 13, 3), ("brute force", 20, 2)])
def test_limit_cycle_aborts_at_once_in_either_phase_and_leaves_no_process(castor_fmu, tmp_path, phase, total, count):
    """The orbits (in this process) and the brute-force runs (two workers and the manager that relays their
    progress): rc 130 within seconds (Ctrl-C took 12-16 s in the brute force once), no file, no process left."""
    rc, err, seconds, left = interrupted(
        ["limit-cycle", "--gear", "somieski", "--set", "sigma=20", "--set", "alpha_sat=0.05", "--set", "M_friction=30",
         "--range", "40:80", "--points", "10", "--brute-force", "10", "--fmu", str(castor_fmu), "--out", "lc.csv"],
        rf"{phase}: [^|]*\|[^|]*\| *(\d+)/{total}", count, tmp_path)
    assert rc == 130 and err.endswith("\ncastor: interrupted\n"), err[-300:]
    assert seconds < 5.0 and left == [], (seconds, left)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def python_sigint():
    """SIGINT raises KeyboardInterrupt here for the test, also when the run inherited it ignored."""
    with sigint_raises():
        yield


@pytest.mark.usefixtures("python_sigint")
def test_an_interrupt_inside_an_fmi_call_is_raised_between_calls_never_as_an_fmu_error(castor_fmu):
    """SIGINT from a timer thread lands mostly inside fmi2DoStep (where the run spends its time):
    run() raises KeyboardInterrupt and returns nothing; the instance is not fatal, and the next run
    is bit for bit a fresh instance's."""
    fmu = CastorFMU(castor_fmu)
    reference = CastorFMU(castor_fmu).run(stop_time=0.2, step_size=1e-4, outputs=["delta"])
    for delay in (0.005, 0.02, 0.05, 0.1):
        timer = threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT))
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            fmu.run(stop_time=50.0, step_size=1e-4, outputs=["delta"])
        timer.join()
        assert not any("fatal" in m or "KeyboardInterrupt" in m for m in fmu.messages), fmu.messages
        again = fmu.run(stop_time=0.2, step_size=1e-4, outputs=["delta"])
        assert again.ok and np.array_equal(again["delta"], reference["delta"])


@pytest.mark.usefixtures("python_sigint")
def test_deferred_interrupts_hold_sigint_until_the_block_or_a_check():
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            reached = [i for i in range(10_000)]     # bytecodes run: the handler ran, and only recorded
            assert len(reached) == 10_000
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            sum(range(10_000))
            interrupt_pending()
            pytest.fail("interrupt_pending() did not raise")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


SIGTERM_DURING_A_WRITE = """
import os, signal, sys
from castor import cli
from castor.io.csv_files import write_rows

def rows():                     # a long table: SIGTERM arrives while its temporary file is being written
    yield [0.0]
    os.kill(os.getpid(), signal.SIGTERM)
    for i in range(10**9):
        yield [float(i)]

cli.cmd_simulate = lambda args: (write_rows(args.out, ["x"], rows()), 0)[1]
sys.exit(cli.main(["simulate", "--out", "run.csv"]))
"""


@pytest.mark.parametrize("sigint", ["default", "ignored"])
def test_sigterm_while_a_csv_is_written_removes_its_temporary(tmp_path, sigint):
    """castor's SIGTERM takes Ctrl-C's path: the write's cleanup runs and removes its hidden .part (a
    SIGTERM killed castor and left a 254 MB .run.csv.PID.HASH.part); 'castor: terminated', status 143.
    Also when castor runs with SIGINT ignored (nohup), where no SIGINT could carry it."""
    preexec = default_sigint if sigint == "default" else (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    proc = subprocess.run([sys.executable, "-c", SIGTERM_DURING_A_WRITE], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, preexec_fn=preexec)
    assert proc.returncode == 143 and proc.stderr == "castor: terminated\n", (proc.returncode, proc.stderr[-2000:])
    assert list(tmp_path.iterdir()) == []           # neither run.csv nor .run.csv.*.part


def test_an_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "table.csv"
    path.write_text("old\n")
    with pytest.raises(KeyboardInterrupt):
        with replaced_atomically(path) as f:
            f.write("half of the new table")
            raise KeyboardInterrupt
    assert path.read_text() == "old\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]
    with replaced_atomically(path) as f:
        f.write("new\n")
    assert path.read_text() == "new\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]
