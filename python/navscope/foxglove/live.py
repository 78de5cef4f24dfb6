"""A run played live through the Foxglove SDK's WebSocket server, for the app's "Open connection".

``LiveServer(run_dir, port=8765, rate=1.0)`` advertises the same channels as the export
(:func:`navscope.foxglove.export.streams`) and plays their messages in time order at ``rate`` times the
data's speed, starting when the first client subscribes. The server advertises the SDK's playback control
(the run's time range): the app's play, pause, speed and seek act on the player; after a seek, and for a
channel a client subscribes to later, the last message of each channel before the current time is sent
first, so that maps, paths and transforms are there at once. At the end the player pauses (status
``Ended``) until a seek or ``stop``. ``serve_run`` runs one until interrupted (Ctrl-C), then stops it.

The SDK's server listens on a private port of 127.0.0.1; clients connect through
:class:`navscope.foxglove.origin.OriginGate` on ``host:port``, which refuses a browser page of any other origin
than the Foxglove app, a file: page or a page of localhost (any web page could otherwise read the run).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.websocket import ServerListener

from navscope.errors import InputError
from navscope.foxglove.export import Stream, load_scene, make_channels, merged, streams
from navscope.foxglove.origin import OriginGate

__all__ = ["LiveServer", "serve_run"]

#: seconds between answering the app's seek and sending the messages at the new time
SEEK_SETTLE = 0.03


class LiveServer(ServerListener):
    """A player of a run directory's Foxglove streams on the SDK's WebSocket server (see the module)."""

    def __init__(
        self, run_dir: str | Path, host: str = "127.0.0.1", port: int = 8765, rate: float = 1.0, autostart: bool = True
    ) -> None:
        import foxglove
        from foxglove.websocket import Capability

        if not (isinstance(rate, (int, float)) and rate > 0 and np.isfinite(rate)):
            raise InputError(f"--rate {rate!r}: must be a positive number (1.0 = the data's own speed)")
        if not (0 <= int(port) <= 65535):
            raise InputError(f"--port {port!r}: must be 0 (any free port) to 65535")
        self.scene = load_scene(run_dir)
        self.streams: list[Stream] = streams(self.scene)
        self.t_start = int(min(int(s.times[0]) for s in self.streams))
        self.t_end = int(max(int(s.times[-1]) for s in self.streams))
        self._lock = threading.Condition()
        self._speed = float(rate)
        self._playing = False
        self._autostart = autostart
        self._seek: int | None = None
        self._seek_answered = False
        self._current = self.t_start
        self._stop = False
        self._ended = False
        self._backfill: set[str] = set()
        self.published = 0
        self._ctx = foxglove.Context()
        self.channels = make_channels(self.streams, context=self._ctx)
        self._by_topic = {s.topic: s for s in self.streams}
        try:
            self.gate = OriginGate(host, int(port), ("127.0.0.1", 0))
        except OSError as exc:
            raise InputError(f"cannot start the Foxglove server on {host}:{port} ({exc})") from None
        try:
            # the SDK's server on a private local port, behind the gate that checks each browser's Origin
            self.server = foxglove.start_server(
                name=f"navscope {self.scene.run_dir.name}",
                host="127.0.0.1",
                port=0,
                capabilities=[Capability.Time],
                server_listener=self,
                context=self._ctx,
                playback_time_range=(self.t_start, self.t_end),
            )
        except (RuntimeError, OSError) as exc:
            self.gate.close()
            raise InputError(f"cannot start the Foxglove server on {host}:{port} ({exc})") from None
        self.gate.upstream = ("127.0.0.1", int(self.server.port))
        self._thread = threading.Thread(target=self._play, name="navscope-foxglove-player", daemon=True)
        self._thread.start()

    # -------------------------------------------------------------------------------- state
    @property
    def port(self) -> int:
        """The port the server listens on (the chosen one when started with port 0): the Origin gate's."""
        return self.gate.port

    @property
    def current_time(self) -> int:
        """The player's position (ns, the data's clock)."""
        return self._current

    def play(self) -> None:
        with self._lock:
            self._playing = True
            self._lock.notify_all()

    def pause(self) -> None:
        with self._lock:
            self._playing = False
            self._lock.notify_all()

    def seek(self, t_ns: int) -> None:
        """Continue from ``t_ns`` (clamped to the run's range)."""
        with self._lock:
            self._seek = int(min(max(int(t_ns), self.t_start), self.t_end))
            self._lock.notify_all()

    def stop(self, timeout: float = 1.0) -> None:
        """Stop the player and the server; returns within about ``timeout`` seconds."""
        with self._lock:
            self._stop = True
            self._lock.notify_all()
        self._thread.join(timeout)
        self.gate.close()
        self.server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # -------------------------------------------------------------------------------- listener
    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._backfill.add(str(channel.topic))
            if self._autostart:
                self._autostart = False
                self._playing = True
            self._lock.notify_all()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None

    def on_playback_control_request(self, request: Any) -> Any:
        """Play, pause, speed and seek from the app; Play at the end starts again from the beginning. The
        answer to a seek (``did_seek``: the app clears its panels) goes out as this returns; the player then
        moves and sends each channel's latest message a moment later, so that they arrive after it."""
        from foxglove.websocket import PlaybackCommand, PlaybackState

        with self._lock:
            if request.playback_speed and request.playback_speed > 0:
                self._speed = float(request.playback_speed)
            play = request.playback_command == PlaybackCommand.Play
            seek = request.seek_time
            if seek is None and play and self._ended:
                seek = self.t_start
            now = self._current
            if seek is not None:
                now = self._seek = int(min(max(int(seek), self.t_start), self.t_end))
                self._seek_answered = True
            self._playing = play
            self._autostart = False
            self._lock.notify_all()
            return PlaybackState(
                status=self._status(),
                current_time=int(now),
                playback_speed=self._speed,
                did_seek=seek is not None,
                request_id=request.request_id,
            )

    def _status(self) -> Any:
        from foxglove.websocket import PlaybackStatus

        if self._ended and self._seek is None:
            return PlaybackStatus.Ended
        return PlaybackStatus.Playing if self._playing else PlaybackStatus.Paused

    def _broadcast_state(self, did_seek: bool = False) -> None:
        from foxglove.websocket import PlaybackState

        self.server.broadcast_playback_state(
            PlaybackState(
                status=self._status(),
                current_time=int(self._current),
                playback_speed=self._speed,
                did_seek=did_seek,
                request_id=None,
            )
        )

    # -------------------------------------------------------------------------------- player
    def _send_latest(self, topics: set[str], t_ns: int) -> None:
        """The last message of each topic at or before ``t_ns`` (what a recorded-data player backfills)."""
        for topic in sorted(topics):
            s = self._by_topic.get(topic)
            if s is None:
                continue
            k = int(np.searchsorted(s.times, t_ns, side="right")) - 1
            if k >= 0:
                self.channels[topic].log(s.build(k), log_time=int(s.times[k]))
                self.published += 1

    def _play(self) -> None:
        it = merged(self.streams)
        pending = next(it, None)
        wall0, data0 = time.monotonic(), self.t_start
        while True:
            with self._lock:
                if self._stop:
                    return
                if self._seek is not None:
                    t = self._seek
                    self._seek = None
                    self._current, self._ended = t, False
                    it = merged(self.streams, start_ns=t)
                    pending = next(it, None)
                    self._backfill = set(self._by_topic)
                    upto = t - 1  # the messages at t itself are played next
                    wall0, data0 = time.monotonic(), t
                    seeked, answered, self._seek_answered = True, self._seek_answered, False
                else:
                    seeked = answered = False
                    upto = self._current  # may repeat a message just sent: harmless, never misses one
                backfill, self._backfill = self._backfill, set()
                playing, speed = self._playing, self._speed
            if seeked and not answered:
                self._broadcast_state(did_seek=True)
            elif seeked:
                time.sleep(SEEK_SETTLE)
            if backfill:
                self._send_latest(backfill, upto)
            if pending is None:
                if not self._ended:
                    self._ended = True
                    self._broadcast_state()
                with self._lock:
                    self._lock.wait(0.05)
                continue
            if not playing:
                with self._lock:
                    self._lock.wait(0.05)
                wall0, data0 = time.monotonic(), self._current
                continue
            t_ns, _, topic, make = pending
            due = wall0 + (t_ns - data0) / 1e9 / speed
            wait = due - time.monotonic()
            if wait > 0:
                with self._lock:
                    self._lock.wait(min(wait, 0.05))
                with self._lock:
                    changed = self._speed != speed
                if changed:  # keep the position, continue at the new speed
                    wall0, data0 = time.monotonic(), self._current
                continue
            self.channels[topic].log(make(), log_time=t_ns)
            self.published += 1
            if t_ns > self._current:
                self._current = t_ns
                self.server.broadcast_time(t_ns)
            pending = next(it, None)


def serve_run(
    run_dir: str | Path,
    host: str = "127.0.0.1",
    port: int = 8765,
    rate: float = 1.0,
    on_start: Callable[[LiveServer], None] | None = None,
    stop: threading.Event | None = None,
) -> int:
    """Serve a run until ``stop`` is set or the process is interrupted (KeyboardInterrupt); the server is
    stopped either way. ``on_start(server)`` is called once it listens. Returns the number of messages sent."""
    srv = LiveServer(run_dir, host=host, port=port, rate=rate)
    try:
        if on_start is not None:
            on_start(srv)
        while not (stop is not None and stop.is_set()):
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        srv.stop()
    return srv.published
