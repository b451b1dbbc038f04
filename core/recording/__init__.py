"""The session recording: frames in, a rerun `.rrd` out, and the same frames back. One owner of the format.

What a recording holds, by entity path (`Paths` names each once; the writer and the reader both use it):
- static: the config (markdown), the robot (its config with the MJCF inlined, so any robot replays), the
  meta (shown worlds, gait names, command labels, format version), a ground box and each body's mesh;
- per frame, on the `sim_time` timeline (and `iteration` while training): each body's transform (rerun's
  xyzw quaternions), qpos (so a replay is exact), commands, gait, measured velocity, torques, foot
  contacts, latents, reward terms, the frame's step and iteration, and the training status;
- events: t-SNE snapshots (`Points2D` with labels) on `sim_time`, training metrics on `iteration`.

A training session records at `TRAIN_RECORD_HZ` frames per simulated second by default (play and replay
sessions at every step), and a size cap writes it in parts (`session_part2.rrd`, …; see `Recorder`).

Per-frame series are buffered and sent with `send_columns` about once a second (an `rr.log` call costs
about 64 µs).
"""

from .format import APP_ID, FORMAT_VERSION, Paths, RecordingError, part_path, session_parts
from .reader import Recording, read_recording
from .writer import Recorder, fresh_session_path

__all__ = [
    "APP_ID",
    "FORMAT_VERSION",
    "Paths",
    "Recorder",
    "Recording",
    "RecordingError",
    "fresh_session_path",
    "part_path",
    "session_parts",
    "read_recording",
]
