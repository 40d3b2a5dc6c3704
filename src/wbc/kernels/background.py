"""Fill numba's on-disk cache in another process while this one steps with the kernels as Python (the first run).

numba's compile holds the interpreter (a thread would starve the run), so
the compile runs in a process of its own, :class:`BackgroundCompile`: it
takes a command's controllers down their paths (``argv``, given by the
caller) and so writes every kernel they use into the cache. Meanwhile the
kernels run as Python (:mod:`wbc.kernels.interpreted`): the same code on the
same arrays, slower but with nothing to compile. When the process ends well,
the kernels' names are bound to their dispatchers again
(:func:`~wbc.kernels.interpreted.use_compiled`, from the thread that waits on
the process, between two of the run's Python statements), whose next calls
load them from the cache (about a second in all); until then, and for good if it fails, the Python twins keep
serving (a failure says so in one line on stderr). A run that ends first
leaves the process to finish: the next run finds the cache filled.

The Python steps are paced (:meth:`BackgroundCompile.pace`): when the
compile gets less than :data:`SHARE` of a core, the cores are short and a
Python step would delay the compile that ends them (a Python contact-QP step
costs about a hundred compiled ones), so the steps wait for it a while. With
a core free for each, as on an idle 2-core machine, they never wait.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from wbc.exceptions import WbcError
from wbc.kernels import interpreted

if TYPE_CHECKING:
    from collections.abc import Sequence


_CURRENT: list[BackgroundCompile] = []  # the one this process started

#: The share of a core the compiling process must get for this one to go on stepping as Python. Below it the two
#: compete for the cores (other programs taking the rest): each Python step then delays the compile that ends them,
#: so the steps wait :data:`WAIT_S` and leave the core to it.
SHARE = 0.75

#: How often the compile's share is measured [s] while the steps run as Python, and how long they wait when it is
#: short of :data:`SHARE` [s] (they resume at once when the compile ends).
CHECK_S, WAIT_S = 0.25, 1.0


def _children_cpu() -> float:
    """The CPU time of this process's children that have ended and been waited for [s]."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cpu_seconds(pid: int) -> float | None:
    """The CPU time process ``pid`` has used [s] (Linux's ``/proc/PID/stat``); ``None`` where it cannot be read."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def current() -> BackgroundCompile | None:
    """The background compile this process started, if it still runs (one at a time)."""
    if _CURRENT and not _CURRENT[0].done:
        return _CURRENT[0]
    return None


def _lock_path(argv: Sequence[str]) -> Path:
    """The file naming the process that compiles ``argv`` into this cache (one per cache and command)."""
    import hashlib

    cache = os.environ.get("NUMBA_CACHE_DIR", "") or str(Path(interpreted.__file__).resolve().parent)
    key = hashlib.sha1("\0".join([cache, *argv[1:]]).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"wbc-first-run-{key}.pid"


def another_compiles(argv: Sequence[str]) -> bool:
    """Whether another live process already compiles ``argv`` into this cache (its lock file names it)."""
    try:
        pid = int(_lock_path(argv).read_text().strip())
        os.kill(pid, 0)
    except (OSError, ValueError):
        return False
    return True


class BackgroundCompile:
    """A process compiling kernels into numba's cache; the kernels of this one run as Python until it is done.

    Attributes:
        what: What compiles, for the messages ("the contact kernel").
        failure: Why the compile failed ('' while it runs or when it succeeded).
    """

    def __init__(self, argv: Sequence[str], what: str, seconds: float, quiet: bool = False,
                 steps: int | None = None) -> None:
        """Start ``argv`` (a Python command that compiles the kernels) and run the kernels as Python meanwhile.

        Args:
            argv: The compiling process's command line.
            what: What it compiles, named in the messages.
            seconds: About how long it takes on a cold cache, its CPU time on a free core [s] (for the message
                and :meth:`pace`).
            quiet: No line on stderr when it starts and when it ends well (a failure is always said).
            steps: The run's length in control steps, if known (:meth:`pace`).

        Raises:
            WbcError: ``argv`` empty.
        """
        if not argv:
            msg = "argv must name the compiling process's command, got an empty one"
            raise WbcError(msg)
        self.what = what
        self.failure = ""
        self._quiet = quiet
        self._start = time.perf_counter()
        #: Time the Python steps waited for the compile, the cores being short [s] (:meth:`pace`).
        self.waited_s = 0.0
        #: The compiling process's CPU time once it has ended well [s] (this process's children's, since it began).
        self.cpu_s = 0.0
        self.seconds, self.steps = seconds, steps
        self._steps = 0
        self._mark: tuple[float, float | None, float, int] = (self._start, None, time.thread_time(), 0)
        self._stopping = False
        self._done = threading.Event()
        self._stderr = tempfile.TemporaryFile(mode="w+")
        interpreted.use_python()
        self._children_cpu = _children_cpu()
        try:
            self._process = subprocess.Popen(list(argv), stdout=subprocess.DEVNULL, stderr=self._stderr,
                                             stdin=subprocess.DEVNULL)
        except OSError as error:
            self._stderr.close()
            self._fail(f"could not start ({error})")
            return
        self._lock = _lock_path(argv)
        try:
            self._lock.write_text(str(self._process.pid))
        except OSError:
            pass  # only other processes' restraint is lost
        _CURRENT[:] = [self]
        self._mark = (time.perf_counter(), cpu_seconds(self._process.pid), time.thread_time(), 0)
        interpreted.pace_with(self.pace)
        if not quiet:
            print(f"wbc: compiling {what} in a background process, once: about {seconds:.0f} s; the steps run as "
                  "Python until it is done", file=sys.stderr, flush=True)
        self._thread = threading.Thread(target=self._watch, name="wbc-background-compile", daemon=True)
        self._thread.start()
        atexit.register(self._at_exit)

    def _at_exit(self) -> None:
        """At this process's end: a compile still running goes on, to fill the cache for the next run; say so."""
        if self._process.poll() is None and not self._stopping:
            print(f"wbc: compiling {self.what} goes on in the background (process {self._process.pid}) and fills "
                  "the cache for the next run", file=sys.stderr, flush=True)

    def pace(self) -> None:
        """Before a step's kernel as Python: every :data:`CHECK_S`, wait :data:`WAIT_S` if the compile is short of cores.

        The compile's share of a core since the last check (its CPU time over
        the wall time, :func:`cpu_seconds`) below :data:`SHARE` means the steps
        take CPU the compile needs. When the run's length is known
        (``steps``), the steps wait only if the rest of the run as Python (the
        last check's CPU per step, times the steps left) would take longer than
        the rest of the compile (``seconds`` of CPU less what it has used):
        a short run, or cheap Python steps, finish before the compile would.
        With a core free for each, or where the share cannot be read, they never wait.
        """
        self._steps += 1
        now = time.perf_counter()
        then, cpu, clock, steps = self._mark
        if now - then < CHECK_S or self._done.is_set():
            return
        used = cpu_seconds(self._process.pid)
        own = time.thread_time()
        if used is not None and cpu is not None and (used - cpu) / (now - then) < SHARE:
            left = None if self.steps is None else (own - clock) / max(self._steps - steps, 1) * max(
                self.steps - self._steps, 0)
            if left is None or left > self.seconds - used:
                self._done.wait(WAIT_S)
                self.waited_s += time.perf_counter() - now
                used = cpu_seconds(self._process.pid)
        self._mark = (time.perf_counter(), used, time.thread_time(), self._steps)

    def _watch(self) -> None:
        code = self._process.wait()  # the wait releases the interpreter: the run steps on
        interpreted.pace_with(None)
        self._stderr.seek(0)
        lines = [line.strip() for line in self._stderr.read().splitlines() if line.strip()]
        self._stderr.close()
        self._lock.unlink(missing_ok=True)
        if code == 0:
            interpreted.use_compiled()
            if not self._quiet:
                self.cpu_s = _children_cpu() - self._children_cpu
                waited = f", the Python steps waiting {self.waited_s:.0f} s of it for cores" if self.waited_s >= 1 else ""
                print(f"wbc: {self.what} compiled in {time.perf_counter() - self._start:.0f} s ({self.cpu_s:.0f} s of "
                      f"CPU){waited}; the steps run on them from now", file=sys.stderr, flush=True)
            self._done.set()
            return
        if self._stopping:
            self.failure = "stopped"
            self._done.set()
            return
        self._fail(f"exit {code}" + (f": {lines[-1]}" if lines else ""))

    def _fail(self, why: str) -> None:
        self.failure = why
        print(f"wbc: compiling {self.what} in the background failed ({why}); the steps go on as Python",
              file=sys.stderr, flush=True)
        self._done.set()

    @property
    def done(self) -> bool:
        """Whether the process has ended (well or not)."""
        return self._done.is_set()

    @property
    def ready(self) -> bool:
        """Whether the cache is filled and the kernels compile (load) again."""
        return self._done.is_set() and not self.failure

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the process to end (at most ``timeout`` [s]); return :attr:`ready`."""
        self._done.wait(timeout)
        return self.ready

    def stop(self) -> None:
        """End the compiling process (the kernels stay as Python)."""
        self._stopping = True
        if self._process.poll() is None:
            self._process.kill()
        self._done.wait(5.0)
