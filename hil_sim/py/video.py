"""An H.264 mp4 of a run from pybullet's renderer, the camera following the robot.

    rec = VideoRecorder(client, "run.mp4", fps=25, size=(640, 480), target_body=body)
    ... every step or host cycle:  rec.maybe_capture(sim_time_s)
    rec.close()                    # -> number of frames written

Frames are taken on simulated time, not wall time: frame k shows the scene at the first
``maybe_capture`` call with ``sim_time_s >= k / fps``, so a run of T s gives about fps * T frames
(frame 0 at t = 0) whatever the real-time factor. A call that passes several frame times (called
less often than 1/fps) writes the same picture for each, so the file keeps its clock.

Rendering: ``getCameraImage`` with ``ER_TINY_RENDERER`` (software, works in DIRECT mode, no OpenGL),
no shadows; about 70 ms a frame at 640x480 for the biped (shared/NOTES.md), i.e. about 1.75 s of
wall time per simulated second at 25 fps. Encoding: the ffmpeg bundled with ``imageio_ffmpeg``,
libx264, yuv420p (even width and height; plays in browsers and common players), in a separate process fed through a pipe.

Camera: looks at ``target_body``'s base (or ``target_link``'s frame) from ``distance_m`` at
``yaw_deg``/``pitch_deg``; the target is re-read every frame, so it follows a walking robot.
``distance_m=None`` picks 2.5 x the largest extent of the body's bounding box at the first frame
(0.3 m at least), which frames the flywheel and the biped alike.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p


class VideoRecorder:
    def __init__(self, client_id: int, path: str | Path, fps: float = 25.0, size: tuple[int, int] = (640, 480),
                 target_body: int | None = None, target_link: int = -1, distance_m: float | None = None,
                 yaw_deg: float = 45.0, pitch_deg: float = -25.0, fov_deg: float = 60.0) -> None:
        if not (isinstance(fps, (int, float)) and 0 < fps <= 240):
            raise ValueError(f"video fps: expected a number in (0, 240], got {fps!r}")
        if (len(size) != 2 or not all(isinstance(s, int) and 16 <= s <= 4096 and s % 2 == 0 for s in size)):
            raise ValueError(f"video size: expected (width, height), each even, in 16..4096, got {size!r}")
        if distance_m is not None and not distance_m > 0:
            raise ValueError(f"video distance_m: expected a number > 0, got {distance_m!r}")
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ValueError(f"video path {str(self.path)!r}: expected a .mp4 file")
        import imageio_ffmpeg

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.client = client_id
        self.fps = float(fps)
        self.size = (int(size[0]), int(size[1]))
        self.body = target_body
        self.link = target_link
        self.distance_m = distance_m
        self.yaw_deg, self.pitch_deg = yaw_deg, pitch_deg
        w, h = self.size
        self._proj = p.computeProjectionMatrixFOV(fov_deg, w / h, 0.02, 50.0, physicsClientId=client_id)
        self._gen = imageio_ffmpeg.write_frames(str(self.path), self.size, pix_fmt_in="rgb24", fps=self.fps,
                                                codec="libx264", macro_block_size=2, ffmpeg_log_level="error")
        self._gen.send(None)
        self.frames = 0  # frames written
        self.renders = 0  # pictures rendered (fewer than frames when calls come less often than 1/fps)
        self._closed = False

    def maybe_capture(self, sim_time_s: float) -> int:
        """Write the frames whose time has come (0, 1 or more copies of one fresh picture); return how many."""
        due = int(np.floor(sim_time_s * self.fps + 1e-6)) + 1 - self.frames  # frames 0..floor(t fps) are due
        if due <= 0 or self._closed:
            return 0
        frame = self._render()
        for _ in range(due):
            self._gen.send(frame)
        self.frames += due
        return due

    def close(self) -> int:
        """Finish the file (waits for ffmpeg); return the number of frames written. Safe to call twice."""
        if not self._closed:
            self._closed = True
            self._gen.close()
        return self.frames

    # ---- internals ------------------------------------------------------------------------------
    def _target(self) -> tuple[float, float, float]:
        if self.body is None:
            return (0.0, 0.0, 0.0)
        if self.link == -1:
            return p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[0]
        return p.getLinkState(self.body, self.link, computeForwardKinematics=True, physicsClientId=self.client)[4]

    def _render(self) -> bytes:
        c = self.client
        if self.distance_m is None:
            extent = 0.0
            if self.body is not None:
                lo, hi = p.getAABB(self.body, -1, physicsClientId=c)
                for link in range(p.getNumJoints(self.body, physicsClientId=c)):
                    a, b = p.getAABB(self.body, link, physicsClientId=c)
                    lo, hi = np.minimum(lo, a), np.maximum(hi, b)
                extent = float(np.max(np.asarray(hi) - np.asarray(lo)))
            self.distance_m = max(0.3, 2.5 * extent)
        view = p.computeViewMatrixFromYawPitchRoll(self._target(), self.distance_m, self.yaw_deg, self.pitch_deg, 0.0,
                                                   2, physicsClientId=c)
        w, h = self.size
        img = p.getCameraImage(w, h, view, self._proj, renderer=p.ER_TINY_RENDERER, shadow=0, physicsClientId=c)
        self.renders += 1
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(h, w, 4)
        return np.ascontiguousarray(rgba[:, :, :3]).tobytes()
