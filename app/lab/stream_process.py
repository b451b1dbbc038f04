"""The browser lab's stream in its own process.

The viewer (viser's server, every page's GUI, the robots' kinematics and each page's messages) runs in a
child process and reads the frame source through a pipe; the source (the Lab: training, play, the sim
thread) stays in the lab's process. In one process the stream's Python work takes the training's GIL: a
stand-in load of 0.17 cores cost training 14 % from a thread of the lab's process and 7 % from a process of
its own (README, "eight pages on a training lab"). The child's viewer is the same `Viewer`, over
`RemoteSource`, a `FrameSource` whose every call is answered by the lab's process.

Both ends speak one request at a time over `calls` (the child's threads take turns on a lock). Changes
from pages go one way on it, and what the source replies to them comes back on `replies`, whenever the
sim thread applies them.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import partial

import numpy as np

from ...core.frames import Frame
from .access import Access
from .source import Change

SAME = "same"
"""a call's answer when the source returned the object it returned last time (a paused replay's frame, an
unchanged t-SNE snapshot): the child reuses its copy, since the viewer compares them by identity"""
KEPT_FRAMES = 512
"""frames each end keeps by the number they were sent under, so the child names a frame it shows rather
than sending it back"""
STATS = ("frames_shown", "cpu_used", "rate_now", "clients", "errors")
"""what the child's viewer reports to the lab's process, every STATS_S"""
STATS_S = 0.25
START_S = 120.0
"""the longest the child may take to start its server [s] (imports and the robot's model)"""


class SharedFlag:
    """An `Event`'s set/clear/is_set over one shared byte, without a lock: a child killed while it waited on
    a multiprocessing Event leaves that Event's lock held, and the lab's next `set()` would hang."""

    def __init__(self, ctx):
        self.value = ctx.RawValue("b", 0)

    def set(self) -> None:
        self.value.value = 1

    def clear(self) -> None:
        self.value.value = 0

    def is_set(self) -> bool:
        return bool(self.value.value)


@dataclass
class FrameRef:
    """A frame the lab's process sent, named by the number it was sent under instead of sent back."""

    id: int


@dataclass
class SourceInfo:
    """What a viewer reads of its source once, when it starts."""

    robot: object
    worlds: np.ndarray
    reward_names: list[str]
    terrain: object
    has_curriculum: bool


def _picklable(value: object) -> object:
    """An exception that crosses the pipe as it is, or as a RuntimeError with its text."""
    try:
        pickle.dumps(value)
        return value
    except Exception:
        return RuntimeError(str(value))


class SourceHost:
    """In the lab's process: answers a child's calls against the real source, on a thread of its own."""

    def __init__(self, source, calls, replies):
        self.source, self.calls, self.replies = source, calls, replies
        self.frames: OrderedDict[int, Frame] = OrderedDict()
        """recent frames sent, by the number they were sent under"""
        self.sent = 0
        self.last: dict[str, object] = {}
        self.reply_lock = threading.Lock()
        self.thread = threading.Thread(target=self._serve, daemon=True, name="leglab-stream-host")

    def _serve(self) -> None:
        while True:
            try:
                name, args = self.calls.recv()
            except (EOFError, OSError):  # the child ended
                return
            if name == "apply":
                try:
                    self._apply(*args)
                except Exception as e:  # a change the source could not take must not end the stream
                    if args[-1] is not None:
                        self._reply(args[-1], e)
                continue
            try:
                out = ("ok", self._answer(name, args))
            except Exception as e:  # the child raises it where the viewer called
                out = ("error", _picklable(e))
            try:
                self.calls.send(out)
            except (OSError, ValueError):
                return

    def _answer(self, name: str, args: tuple) -> object:
        src = self.source
        if name == "sample":
            frame = src.sample(*args)
            paused = src.paused.is_set()
            if frame is None:
                return None, None, paused
            if frame is self.last.get("sample"):
                return SAME, self.sent, paused
            self.last["sample"] = frame
            self.sent += 1
            key = self.sent
            self.frames[key] = frame
            while len(self.frames) > KEPT_FRAMES:
                self.frames.popitem(last=False)
            return frame, key, paused
        if name == "get":
            return getattr(src, args[0], None)
        args = tuple(self.frames.get(a.id) if isinstance(a, FrameRef) else a for a in args)
        out = getattr(src, name)(*args)
        if name == "embedding":
            if out is not None and out is self.last.get(name):
                return SAME
            self.last[name] = out
        return out

    def _apply(self, label, value, worlds, rid) -> None:
        reply = partial(self._reply, rid) if rid is not None else None
        self.source.apply(Change(label, value, worlds, reply))

    def _reply(self, rid: int, applied: object) -> None:
        with self.reply_lock:
            try:
                self.replies.send((rid, _picklable(applied)))
            except (OSError, ValueError):  # the child ended
                pass


class _Paused:
    """The source's `paused`, as of the last frame the child sampled."""

    def __init__(self):
        self.value = False

    def is_set(self) -> bool:
        return self.value


class RemoteSource:
    """In the child: a `FrameSource` whose every call is answered by the lab's process."""

    def __init__(self, info: SourceInfo, calls, replies):
        self.robot, self.worlds, self.reward_names = info.robot, info.worlds, info.reward_names
        self.terrain = info.terrain
        if info.has_curriculum:
            self.curriculum = partial(self._call, "curriculum")
        self.paused = _Paused()
        self.calls, self.replies = calls, replies
        self.lock = threading.Lock()
        self.frames: OrderedDict[int, Frame] = OrderedDict()
        self.ids: dict[int, int] = {}
        """id() of a frame here → the number the lab's process sent it under"""
        self.last: dict[str, object] = {}
        self.pending: dict[int, object] = {}
        self.next_id = 0
        threading.Thread(target=self._read_replies, daemon=True, name="leglab-stream-replies").start()

    def _call(self, name: str, *args):
        args = tuple(
            FrameRef(self.ids[id(a)]) if isinstance(a, Frame) and id(a) in self.ids else a for a in args
        )
        with self.lock:
            self.calls.send((name, args))
            kind, out = self.calls.recv()
        if kind == "error":
            raise out
        return out

    def sample(self, dt_wall: float) -> Frame | None:
        frame, key, paused = self._call("sample", dt_wall)
        self.paused.value = paused
        if frame is None:
            return None
        if isinstance(frame, str):  # SAME: the frame sampled last, which this end keeps
            return self.frames.get(key)
        self.frames[key] = frame
        self.ids[id(frame)] = key
        while len(self.frames) > KEPT_FRAMES:
            _, old = self.frames.popitem(last=False)
            self.ids.pop(id(old), None)
        return frame

    def controls(self):
        return self._call("controls")

    def control_values(self, frame: Frame, k: int):
        return self._call("control_values", frame, k)

    def status(self, frame: Frame | None):
        return self._call("status", frame)

    def embedding(self):
        out = self._call("embedding")
        if isinstance(out, str) and out == SAME:
            return self.last.get("embedding")
        self.last["embedding"] = out
        return out

    def notices(self):
        return self._call("notices")

    @property
    def latent_title(self) -> str | None:
        return self._call("get", "latent_title")

    def apply(self, change: Change) -> None:
        with self.lock:
            rid = None
            if change.reply is not None:
                rid, self.next_id = self.next_id, self.next_id + 1
                self.pending[rid] = change.reply
            self.calls.send(("apply", (change.label, change.value, change.worlds, rid)))

    def _read_replies(self) -> None:
        while True:
            try:
                rid, applied = self.replies.recv()
            except (EOFError, OSError):
                return
            reply = self.pending.pop(rid, None)
            if reply is not None:
                try:
                    reply(applied)
                except Exception:  # a page that left before its reply came
                    pass

    def start(self) -> None:
        pass

    def shutdown(self) -> None:
        pass


def _child(info, host, port, access, cpu_share, calls, replies, streaming, stop, stats, ready) -> None:
    """The child's main: a viewer over the remote source, until `stop`."""
    from .viewer import Viewer

    # Ctrl-C reaches the whole process group: the lab's process stops this one, after saving its run
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    try:
        viewer = Viewer(
            RemoteSource(info, calls, replies), host=host, port=port, access=access, cpu_share=cpu_share
        )
    except Exception as e:
        ready.send(("error", _picklable(e)))
        return
    viewer.streaming = streaming
    viewer.start()
    ready.send(("ok", viewer.url))
    while not stop.is_set() and (parent is None or parent.is_alive()):  # a killed lab leaves no stream
        time.sleep(STATS_S)
        stats[:] = [float(getattr(viewer, n)) for n in STATS[:3]] + [viewer.num_clients, viewer.errors]
    viewer.stop()


class StreamProcess:
    """The lab's stream as a child process, with the face `leglab serve` and the bench use of a `Viewer`:
    `url`, `start`, `stop`, `streaming`, and the viewer's figures (`frames_shown`, `cpu_used`, …)."""

    def __init__(
        self,
        source,
        host: str = "127.0.0.1",
        port: int = 8080,
        access: Access | None = None,
        cpu_share: float | None = None,
    ):
        from .viewer import STREAM_CPU_SHARE, check_port

        check_port(host, port)
        ctx = multiprocessing.get_context("spawn")  # a fork would copy the sim's threads' locks mid-use
        calls, child_calls = ctx.Pipe()
        replies, child_replies = ctx.Pipe()
        ready, child_ready = ctx.Pipe(duplex=False)
        self.streaming, self._stop = SharedFlag(ctx), SharedFlag(ctx)
        self.streaming.set()
        self._stats = ctx.RawArray("d", len(STATS))
        info = SourceInfo(
            source.robot,
            np.asarray(source.worlds),
            list(source.reward_names),
            getattr(source, "terrain", None),
            callable(getattr(source, "curriculum", None)),
        )
        args = (info, host, port, access or Access(), cpu_share or STREAM_CPU_SHARE)
        args += (child_calls, child_replies, self.streaming, self._stop, self._stats, child_ready)
        self.process = ctx.Process(target=_child, args=args, daemon=True, name="leglab-stream")
        self.host = SourceHost(source, calls, replies)
        self.process.start()
        child_calls.close(), child_replies.close(), child_ready.close()
        self.host.thread.start()
        if not ready.poll(START_S):
            self.process.kill()
            raise RuntimeError(f"the lab's stream process did not start within {START_S:.0f} s")
        kind, out = ready.recv()
        if kind == "error":
            self.process.join(timeout=5)
            raise out
        self.url: str = out

    def start(self) -> None:
        """The child streams from the moment it started; kept so callers treat it as a `Viewer`."""

    def stop(self) -> None:
        self._stop.set()
        self.process.join(timeout=10)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5)

    def _stat(self, name: str) -> float:
        return float(self._stats[STATS.index(name)])

    @property
    def frames_shown(self) -> int:
        return int(self._stat("frames_shown"))

    @property
    def cpu_used(self) -> float:
        """cores the child's stream used over its last window (its viewer thread and viser's loop)"""
        return self._stat("cpu_used")

    @property
    def rate_now(self) -> float:
        return self._stat("rate_now")

    @property
    def num_clients(self) -> int:
        return int(self._stat("clients"))

    @property
    def errors(self) -> int:
        return int(self._stat("errors"))
