"""`leglab export-html`: one self-contained HTML page of a recorded scene, viewable offline.

The recording is replayed into a viser scene serializer (a `.viser` stream of scene messages with sleeps),
which is embedded as base64 into viser's own single-file client. A small script hands it to the client as
its `playbackPath`, through a blob URL, before the client starts.
"""

from __future__ import annotations

import base64
from pathlib import Path

import viser
from mjviser import ViserMujocoScene

from ...core.frames import Kinematics, display_offsets
from ...core.recording import read_recording
from ..lab.display import display_model, setup_scene


def serialize_recording(rrd: Path, fps: float = 25.0, max_seconds: float | None = 60.0) -> bytes:
    rec = read_recording(rrd)
    robot, frames = rec.robot, rec.frames
    model = display_model(robot)  # the live page's low-poly robot and ground: light for software WebGL
    kin = Kinematics(model, robot.foot_sites, display_offsets(frames[0].qpos.shape[0]))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = ViserMujocoScene(server, model, frames[0].qpos.shape[0])
        setup_scene(server)
        scene.camera_tracking_enabled = False
        ser = server.get_scene_serializer()
        t0, last = frames[0].t, None
        for f in frames:
            if max_seconds is not None and f.t - t0 > max_seconds:
                break
            if last is not None and f.t - last < 1.0 / fps - 1e-9:
                continue
            poses = kin(f.qpos)
            scene.update_from_arrays(poses.xpos, poses.xmat)
            ser.insert_sleep(0.0 if last is None else float(f.t - last))
            last = f.t
        return ser.serialize()
    finally:
        server.stop()


def client_html() -> str:
    path = Path(viser.__file__).parent / "client" / "build" / "index.html"
    if not path.is_file():
        raise FileNotFoundError(f"viser's client build is missing at {path}")
    return path.read_text()


def export_html(rrd: Path, out: Path, fps: float = 25.0, max_seconds: float | None = 60.0) -> Path:
    data = serialize_recording(rrd, fps, max_seconds)
    b64 = base64.b64encode(data).decode()
    boot = (
        "<script>(function(){var p=new URLSearchParams(location.search);if(p.has('playbackPath'))return;"
        f"var b=atob('{b64}');var u=new Uint8Array(b.length);for(var i=0;i<b.length;i++)u[i]=b.charCodeAt(i);"
        "var url=URL.createObjectURL(new Blob([u],{type:'application/octet-stream'}));"
        "p.set('playbackPath',url);history.replaceState(null,'','?'+p.toString()+location.hash);})();</script>"
    )
    html = client_html()
    i = html.find("<head>")
    if i < 0:
        raise ValueError("viser's client page has no <head>")
    html = html[: i + 6] + boot + html[i + 6 :]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(html)
    return out


__all__ = ["export_html", "serialize_recording"]
