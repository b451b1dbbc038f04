"""A page without a browser: a websocket client that speaks viser's protocol, for benches and tests.

viser counts a client as connected once it has sent its first camera message (as the page does on load),
so the client sends one; it then drains every server message, decoding the GUI ones to learn each control's
uuid by its label. `send` writes any message (or raw bytes) the way a page, or a hostile one, would.
"""

from __future__ import annotations

import threading
import time

import msgspec
import viser
import zstandard
from websockets.sync.client import connect


class PageClient:
    def __init__(self, url: str, decode: bool = True):
        self.ws = connect(
            url.replace("http://", "ws://"),
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            compression=None,
        )
        self.bytes = 0
        self.messages = 0
        self.frames = 0
        """FrameMessage windows received: the scene updates a page would draw"""
        self.controls: dict[str, str] = {}
        """GUI label → uuid, from the GUI messages seen so far"""
        self.notifications: list[str] = []
        self.closed = threading.Event()
        self.decode = decode
        """read the GUI messages (labels, notifications); a page that only drains sets it False"""
        self._zstd = zstandard.ZstdDecompressor()
        self.send(
            {
                "type": "ViewerCameraMessage",
                "wxyz": (1.0, 0.0, 0.0, 0.0),
                "position": (-1.0, -1.4, 0.7),
                "fov": 1.0,
                "near": 0.01,
                "far": 100.0,
                "image_height": 600,
                "image_width": 800,
                "look_at": (0.0, 0.0, 0.0),
                "up_direction": (0.0, 0.0, 1.0),
            }
        )
        self._thread = threading.Thread(target=self._drain, daemon=True, name="leglab-page-client")
        self._thread.start()

    def send(self, message: dict | bytes) -> None:
        self.ws.send(message if isinstance(message, bytes) else msgspec.msgpack.encode(message))

    def set_value(self, label: str, value) -> None:
        """What a page sends when its user changes the control labelled `label`.

        The controls arrive one message at a time, so this waits for the label as a user waits to see it."""
        self.send({"type": "GuiUpdateMessage", "uuid": self.wait_for(label), "updates": {"value": value}})

    def wait_for(self, label: str, timeout: float = 30.0) -> str:
        deadline = time.time() + timeout
        while label not in self.controls:
            if time.time() > deadline or self.closed.is_set():
                raise TimeoutError(f"the page never got a control labelled {label!r}")
            time.sleep(0.02)
        return self.controls[label]

    def _drain(self) -> None:
        try:
            for raw in self.ws:
                self.messages += 1
                self.bytes += len(raw)
                if self.decode and isinstance(raw, bytes):
                    self._read(raw)
        except Exception:
            pass
        finally:
            self.closed.set()

    def _read(self, raw: bytes) -> None:
        n, c = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
        inner = msgspec.msgpack.decode(self._zstd.decompress(raw[16 : 16 + c], max_output_size=n))
        for m in inner.get("messages", ()):
            kind = m.get("type", "")
            if kind == "FrameMessage" or kind == "SceneNodeUpdateMessage":
                self.frames += 1
            elif kind.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
                label = m["props"].get("label")
                if isinstance(label, str):
                    self.controls[label] = m["uuid"]
            elif kind == "NotificationShowMessage":
                self.notifications.append(str(m.get("props", {}).get("title", "")))

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:
            pass
