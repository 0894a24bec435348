"""hairgen.processes: a child program's environment, its connection, and that leaving its `with`
block always ends and reaps it."""

from __future__ import annotations

import os
import signal
import sys
import threading

import pytest

from hairgen import processes
from hairgen.processes import Child

ECHO = """
import sys
from hairgen.processes import parent
conn = parent()
print("started")
while True:
    message = conn.recv()
    if message == "crash":
        print("about to crash", file=sys.stderr)
        sys.stderr.flush()
        import os, signal
        os.kill(os.getpid(), signal.SIGSEGV)
    if message != "quiet":
        conn.send(("echo", message))
"""


def python(code: str) -> list[str]:
    return [sys.executable, "-P", "-c", code]


def test_the_environment_puts_this_hairgen_first_and_keeps_what_is_set():
    env = processes.child_env({"HAIRGEN_TEST_VALUE": "1"})
    assert env["PYTHONPATH"].split(os.pathsep)[0] == processes.ROOT
    assert os.path.isfile(os.path.join(processes.ROOT, "hairgen", "processes.py"))
    assert env["HAIRGEN_TEST_VALUE"] == "1" and env["PATH"] == os.environ["PATH"]


def test_messages_go_both_ways_and_a_silent_child_times_out():
    with Child(python(ECHO)) as child:
        child.send({"any": ("picklable", 1.5)})
        assert child.receive(30.0) == ("echo", {"any": ("picklable", 1.5)})
        child.send("quiet")
        with pytest.raises(TimeoutError):
            child.receive(0.2)
        assert child.alive()
        assert child.last_line() == "started"  # its stdout goes to its log, not the pipe


def test_a_crash_is_reported_with_the_last_line_it_wrote():
    with Child(python(ECHO)) as child:
        child.send("crash")
        with pytest.raises(EOFError):
            child.receive(30.0)
        assert child.ending(30.0) == "was killed by SIGSEGV"
        assert child.last_line() == "about to crash"


@pytest.mark.parametrize("raised", [RuntimeError, KeyboardInterrupt])
def test_leaving_the_block_kills_and_reaps_the_child(raised):
    with pytest.raises(raised):
        with Child(python("import time; time.sleep(600)"), connect=False) as child:
            raise raised()
    assert child.process.returncode == -signal.SIGKILL  # reaped here: its status is known
    with pytest.raises(ChildProcessError):
        os.waitpid(child.pid, os.WNOHANG)


def test_a_child_of_its_own_group_is_killed_with_what_it_started():
    code = ("import subprocess, sys, time\n"
            "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\n"
            "print(p.pid, flush=True)\n"
            "time.sleep(600)\n")
    with Child(python(code), connect=False, own_group=True) as child:
        for _ in range(600):
            if child.last_line():
                break
            threading.Event().wait(0.05)
        grandchild = int(child.last_line())
    for _ in range(600):  # killed with its group (then a zombie until its new parent reaps it)
        if _state(grandchild) in (None, "Z"):
            break
        threading.Event().wait(0.05)
    assert _state(grandchild) in (None, "Z")


def _state(pid: int) -> str | None:
    """The process's state letter from /proc (None: it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return None


def test_a_fork_with_another_thread_running_is_refused_out_loud():
    import multiprocessing

    alone = processes.may_fork("the test's helper")
    assert alone == ("fork" in multiprocessing.get_all_start_methods())
    release = threading.Event()
    other = threading.Thread(target=release.wait, name="someone-else")
    other.start()
    try:
        with pytest.warns(RuntimeWarning, match=r"the test's helper runs on one core, not "
                                                r"forked: other threads are running "
                                                r"\(someone-else\)"):
            assert processes.may_fork("the test's helper") is False
    finally:
        release.set()
        other.join()


def test_a_forked_copy_leaves_the_child_to_the_process_that_started_it():
    """`hairgen serve` lends its preview worker to forked builds: a build that gives up on the
    worker (closing its copy) must not kill it or cut the server's connection to it."""
    with Child(python(ECHO)) as child:
        pid = os.fork()
        if pid == 0:
            try:
                child.close()
            finally:
                os._exit(0)
        os.waitpid(pid, 0)
        child.send("still here")
        assert child.receive(30.0) == ("echo", "still here")
