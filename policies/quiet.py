"""rsl_rl's and tensorboard's output kept out of the way: our own progress line instead of rsl_rl's block per
iteration, one warning line instead of a writer thread's traceback on a full disk."""

from __future__ import annotations

import contextlib
import io
import sys
import threading

from rsl_rl.utils import logger as rsl_logger

# rsl_rl's logger prints a block per iteration and we print our own progress line instead. Silencing its
# module's print, rather than swapping sys.stdout, leaves other threads' output (and pytest's capture) alone:
# the lab trains in a thread while commands run in the main one.
rsl_logger.print = lambda *args, **kwargs: None
_QUIET = threading.Lock()
_excepthook = threading.excepthook


def _quiet_tensorboard_thread(args) -> None:
    """tensorboard's writer thread dies on a full disk with a traceback; say it in one line instead (the
    training thread then stops logging to it, see `_hook_logger`)."""
    tb, files = args.exc_traceback, []
    while tb is not None:
        files.append(tb.tb_frame.f_code.co_filename)
        tb = tb.tb_next
    if issubclass(args.exc_type, OSError) and any("tensorboard" in f for f in files):
        print(f"warning: tensorboard events not written ({args.exc_value})", file=sys.stderr, flush=True)
        return
    _excepthook(args)


threading.excepthook = _quiet_tensorboard_thread


@contextlib.contextmanager
def silenced():
    """Swallow rsl_rl's printouts. sys.stdout is one global: two trainers (the lab's thread and a command in
    the main thread) that swapped it at once could each restore the other's stand-in, leaving a closed
    stream as sys.stdout, so the swaps take turns."""
    with _QUIET, contextlib.redirect_stdout(io.StringIO()):
        yield


class NullWriter:
    """Stands in for a tensorboard writer that failed: every call does nothing."""

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


def warn(msg: str) -> None:
    print(f"warning: {msg}", file=sys.stderr, flush=True)


def reason(e: OSError) -> str:
    """What went wrong with a write, briefly ("No space left on device")."""
    return str(e.strerror or e)
