"""The live view, without ROS: a Foxglove WebSocket server (``foxglove-sdk``) that serves
every topic of the contract as its ROS 2 type, and the page that shows a trial in a
browser. The live node feeds it from DDS, ``replay --live`` from a bag, both through
``put(topic, cdr_bytes)``.

- Each topic is a channel with schema encoding ``ros2msg`` (the full definition text, the
  same the bags store: ``rosbag2.message_definition``) and message encoding ``cdr``:
  the serialized bytes go out untouched, logged at the message's own stamp (sim time).
  The newest sim time (``/clock``, or any plant stream's stamp) is the server's time, sent
  at most every ``TIME_EVERY`` wall seconds.
- The SDK latches nothing, so the view keeps what a client joining mid-trial needs and
  sends it again when a client subscribes: the announcements (``/fuel/leak``,
  ``/fuel/diagnosis``), the current trial's events, its imbalance so far and its best
  achievable. The SDK's Python API cannot address one client, so the other subscribers of
  that channel get the copies too (same bytes, same log time).
- ``/live/best_achievable`` (JSON, ``LIMIT_TOPIC``): the limit of the trial's fault
  (``best_achievable.for_trial``), for the page's reference line: computed while a client
  watches it, once per scenario, in a child process at the lowest priority.
- Every client has a queue of ``backlog`` messages in the SDK; when it is full the oldest
  is dropped (as foxglove_bridge does), so a slow or stalled client costs the caller of
  ``put`` nothing but a copy into that queue. Its control queue (server time, status) is
  as long; a client that reads nothing at all is dropped by the SDK once that fills.
- The page (``share/c130_bringup/live/``: plain HTML, CSS and JS, no build step and no
  CDN) is served over HTTP on ``http_port``, with ``/config.json`` telling it the
  WebSocket port; it speaks the same protocol (subprotocol ``foxglove.sdk.v1``) and
  decodes the CDR itself from the advertised schemas.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import foxglove
from ament_index_python.packages import get_package_share_directory
from foxglove.websocket import Capability
from mcap.well_known import MessageEncoding, SchemaEncoding

from c130_bringup.bags import rosbag2
from c130_fuel_sim import cdr, protocol
from c130_fuel_sim.parameters import Param, ParameterError

#: The JSON channel with the best achievable of the current trial's fault.
LIMIT_TOPIC = "/live/best_achievable"
LIMIT_SCHEMA = {
    "title": "c130.BestAchievable", "type": "object",
    "description": "The lowest imbalance any valve sequence reaches for the trial's scenario "
                   "(fault: its canonical form) on the noiseless model (c130_fuel_sim.limit), "
                   "with that sequence's imbalance at each step; available is false, with the "
                   "reason, for a start event that names no scenario.",
    "properties": {
        "run": {"type": "string"}, "trial": {"type": "integer"},
        "fault": {"type": "string"}, "tank": {"type": "string"},
        "start_ns": {"type": "integer"}, "dt": {"type": "number"},
        "available": {"type": "boolean"}, "reason": {"type": "string"},
        "max_imbalance": {"type": "number"}, "total_imbalance": {"type": "number"},
        "imbalance": {"type": "array", "items": {"type": "number"}},
        "beam": {"type": "integer"}},
}
#: Wall seconds between two broadcasts of the server's time (sim time from /clock): a
#: lockstep graph sends a thousand clocks a second, and the SDK sends time on each
#: client's control queue, whose overflow drops the client.
TIME_EVERY = 0.1
#: Topics stamped with a plant step's sim time: the newest stamp of any of them is the
#: server's time (as /clock is; a client that watches the levels need not read /clock too).
SIM_TIME_TOPICS = (protocol.CLOCK, protocol.LEVELS, protocol.TRUE_LEVELS, protocol.VALVES,
                   protocol.IMBALANCE, protocol.TRIAL_EVENTS, protocol.ESTIMATED_LEVELS)
#: Messages of the current trial's imbalance kept to send again to a client that joins.
HISTORY = 1000
#: What a client that joins late is sent again: read whether or not anyone watches.
KEPT_TOPICS = (protocol.TRIAL_EVENTS, protocol.LEAK, protocol.DIAGNOSIS)
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"),
              "/index.html": ("index.html", "text/html; charset=utf-8"),
              "/live.js": ("live.js", "text/javascript; charset=utf-8"),
              "/live.css": ("live.css", "text/css; charset=utf-8")}

PARAMETERS = (
    Param("address", "127.0.0.1", "the address the WebSocket server and the page listen on "
          "(0.0.0.0: every interface)"),
    Param("port", 8765, "the Foxglove WebSocket port (0: any free port, logged)",
          bounds=(0, 65535)),
    Param("http_port", 8080, "the page's HTTP port (0: any free port, logged)",
          bounds=(0, 65535)),
    Param("topics", list(protocol.CONTRACT_TOPICS), "the topics served (a whitelist of the "
          "contract's topics)", choices=protocol.CONTRACT_TOPICS),
    Param("backlog", 1024, "messages queued per client; when full, the oldest is dropped",
          bounds=(16, 1_000_000)),
    Param("priority", "idle", "the live node's CPU priority, for every thread: idle "
          "(SCHED_IDLE: only the CPU nothing else wants), low (nice 10) or normal; under load "
          "the view falls behind, not the graph", choices=("idle", "low", "normal")),
    Param("limit_beam", 128, "states the best-achievable search keeps per step (its maximum "
          "is exact whatever the beam; c130_fuel_sim.limit)", bounds=(1, 65536)),
)


def page_directory() -> Path:
    return Path(get_package_share_directory("c130_bringup")) / "live"


def best_achievable(trial: dict[str, str], beam: int, children: set | None = None,
                    timeout: float = 300.0) -> dict:
    """``best_achievable.for_trial`` in a child process at nice 19: numba and the search's
    memory stay out of the live node, its CPU takes the lowest priority, and the GIL is
    not held while it runs. The child is in ``children`` while it runs (to be stopped with
    the view)."""
    child = subprocess.Popen([sys.executable, "-m", "c130_bringup.analysis.best_achievable", "--trial",
                              "--beam", str(beam)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: os.nice(19))
    if children is not None:
        children.add(child)
    try:
        out, err = child.communicate(json.dumps(trial), timeout=timeout)
    finally:
        child.kill()
        child.wait()
        if children is not None:
            children.discard(child)
    if child.returncode != 0:
        raise RuntimeError((err.strip().splitlines() or [f"exit {child.returncode}"])[-1])
    return json.loads(out)


class LiveView:
    """The server, its channels, what it keeps for late joiners, and the page. ``topics``
    maps each topic to serve to its type name (``sensor_msgs/msg/JointState``)."""

    def __init__(self, topics: dict[str, str], address: str = "127.0.0.1", port: int = 8765,
                 http_port: int = 8080, backlog: int = 1024, limit_beam: int = 128,
                 name: str = "c130 fuel system", on_change=None):
        self.limit_beam, self.on_change = limit_beam, on_change
        """``on_change(wanted_changed)``: a client subscribed or unsubscribed (from the SDK's
        threads); ``wanted_changed`` when ``wanted()`` is no longer what it was."""
        self.lock = threading.Lock()
        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {}
        for topic, type_name in topics.items():
            self.add_channel(topic, type_name)
        self.limit_channel = foxglove.Channel(LIMIT_TOPIC, schema=LIMIT_SCHEMA,
                                              context=self.context) \
            if protocol.TRIAL_EVENTS in topics else None
        self.kept: dict[str, list[tuple[bytes, int]]] = {}
        """What is sent again on a subscription, by topic: (data, log time)."""
        self.trial_started: tuple[bytes, int] | None = None  # the newest start event, stamp
        self.history: deque[tuple[bytes, int]] = deque(maxlen=HISTORY)
        self.history_frame = b""
        self.watchers: dict[str, set[int]] = {}  # topic -> ids of the clients subscribed
        self.limits: dict[tuple, dict] = {}
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="best_achievable")
        self.children: set[subprocess.Popen] = set()
        self.time_ns, self.time_sent_ns, self.time_sent_at = -1, -1, 0.0
        try:
            self.server = foxglove.start_server(
                name=name, host=address, port=port, capabilities=[Capability.Time],
                # LiveView has the two callbacks it uses; the SDK's Protocol lists every
                # one, with a no-op body (not subclassed: the SDK is handed what it was)
                server_listener=self,  # type: ignore[arg-type]
                supported_encodings=[MessageEncoding.CDR, "json"],
                context=self.context, message_backlog_size=backlog)
        except Exception as err:  # the SDK's error for an address in use or refused
            raise ParameterError(f"parameter 'port' is {port}; the WebSocket server cannot "
                                 f"listen on {address}:{port} ({err})") from None
        try:
            self.page = PageServer(address, http_port, self.server.port)
        except OSError as err:
            self.server.stop()
            raise ParameterError(f"parameter 'http_port' is {http_port}; the page cannot be "
                                 f"served on {address}:{http_port} ({err.strerror})") from None
        self.port, self.http_port = self.server.port, self.page.server_address[1]
        self.closed = threading.Event()
        self.ticker = threading.Thread(target=self._send_time_later, name="live_time",
                                       daemon=True)
        self.ticker.start()

    def add_channel(self, topic: str, type_name: str) -> None:
        """Serve ``topic`` (advertised to the clients at once), as ROS 2 type ``type_name``
        (``sensor_msgs/msg/JointState``), with the definition text the bags store."""
        definition = rosbag2.message_definition(type_name).encode()
        self.channels[topic] = foxglove.Channel(
            topic, schema=foxglove.Schema(name=type_name, encoding=SchemaEncoding.ROS2,
                                          data=definition),
            message_encoding=MessageEncoding.CDR, context=self.context)

    # --- in ----------------------------------------------------------------------------
    def put(self, topic: str, data: bytes) -> None:
        """One serialized message of ``topic``: out to every subscriber at once (the SDK
        queues it per client and never blocks), and kept if a late joiner needs it."""
        channel = self.channels.get(topic)
        if channel is None:
            return
        stamp = cdr.stamp_ns(data)
        channel.log(data, log_time=stamp)
        if topic in (protocol.CLOCK, protocol.TRIAL_EVENTS) or \
                (topic in SIM_TIME_TOPICS and stamp > self.time_ns):  # (a new plant: back)
            self._time(stamp)
        if topic == protocol.IMBALANCE:
            self._keep_history(data, stamp)
        elif topic == protocol.TRIAL_EVENTS:
            self._on_event(data, stamp)
        elif topic in (protocol.LEAK, protocol.DIAGNOSIS):
            with self.lock:
                self.kept[topic] = [(data, stamp)]

    def _time(self, stamp: int) -> None:
        self.time_ns = stamp
        now = time.monotonic()
        if now - self.time_sent_at >= TIME_EVERY:
            self.time_sent_at, self.time_sent_ns = now, stamp
            self.server.broadcast_time(stamp)

    def _send_time_later(self) -> None:
        """The newest sim time that the throttle held back (a trial's last steps)."""
        while not self.closed.wait(TIME_EVERY):
            if self.time_ns != self.time_sent_ns and \
                    time.monotonic() - self.time_sent_at >= TIME_EVERY:
                self._time(self.time_ns)

    def _keep_history(self, data: bytes, stamp: int) -> None:
        """The current trial's imbalance: a new trial frame starts it afresh (one topic of
        one writer arrives in order)."""
        frame = cdr.frame_id(data)
        with self.lock:
            if frame != self.history_frame:
                self.history.clear()
                self.history_frame = frame
            self.history.append((data, stamp))

    def _on_event(self, data: bytes, stamp: int) -> None:
        """A trial event, told apart without decoding it (``cdr.first_status``): the plant sends its
        events in order, so a start is the newest trial and an end that follows it is that
        trial's (an aborted trial ends before the next one starts)."""
        name, event = cdr.first_status(data)
        if name != protocol.TRIAL_STATUS:
            return
        with self.lock:
            if event == protocol.TRIAL_STARTED:
                self.trial_started = (data, stamp)
                self.kept[protocol.TRIAL_EVENTS] = [(data, stamp)]
                self.kept.pop(LIMIT_TOPIC, None)
                wanted = bool(self.watchers.get(LIMIT_TOPIC))
            else:
                if self.trial_started is not None:
                    self.kept[protocol.TRIAL_EVENTS].append((data, stamp))
                return
        if wanted:
            self._best_achievable(data, stamp)

    def _best_achievable(self, started: bytes, stamp: int) -> None:
        """The limit of the trial that ``started`` (its start event) began, on
        ``LIMIT_TOPIC``: decoded, looked up in the cache or, once per scenario, searched,
        all in the worker thread (asked for only while a client watches it)."""
        def publish(found: dict, values: dict) -> None:
            message = {**found, "run": values.get("run", ""),
                       "trial": int(values.get("trial", -1)), "start_ns": stamp}
            data = json.dumps(message).encode()
            with self.lock:
                if self.trial_started is None or self.trial_started[1] != stamp:
                    return  # another trial has started meanwhile
                self.kept[LIMIT_TOPIC] = [(data, stamp)]
            channel = self.limit_channel
            assert channel is not None  # a client watches it, so the view serves it
            channel.log(data, log_time=stamp)

        def compute():
            values = protocol.find_status(cdr.decode_diagnostic_array(started),
                                          protocol.TRIAL_STATUS)
            assert values is not None  # a start event: _on_event read its status
            key = tuple(values.get(k, "") for k in ("scenario", "fault", "leak_constant",
                                                    "onset_step", "dt"))
            if key not in self.limits:
                try:
                    self.limits[key] = best_achievable(values, self.limit_beam,
                                                       self.children)
                except Exception as err:  # a field out of range: the page says why
                    self.limits[key] = {"fault": values.get("scenario", values.get("fault", "")),
                                        "available": False,
                                        "reason": f"{type(err).__name__}: {err}"}
            publish(self.limits[key], values)
        self.worker.submit(compute)

    # --- the SDK's listener (its threads) ------------------------------------------------
    def on_subscribe(self, client, channel) -> None:
        """Send what a late joiner needs: the SDK's log goes to every subscriber of the
        channel, this one included (it is subscribed before this is called)."""
        with self.lock:
            before = self._wanted()
            self.watchers.setdefault(channel.topic, set()).add(client.id)
            changed = self._wanted() != before
            again = list(self.history) if channel.topic == protocol.IMBALANCE else \
                list(self.kept.get(channel.topic, ()))
            started = self.trial_started if channel.topic == LIMIT_TOPIC and not again \
                else None
        target = self.limit_channel if channel.topic == LIMIT_TOPIC else \
            self.channels.get(channel.topic)
        assert target is not None  # a channel of the view's own context: one it serves
        for data, stamp in again:
            target.log(data, log_time=stamp)
        if started is not None:
            self._best_achievable(*started)
        if self.on_change is not None:
            self.on_change(changed)

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            before = self._wanted()
            self.watchers.get(channel.topic, set()).discard(client.id)
            changed = self._wanted() != before
        if self.on_change is not None:
            self.on_change(changed)

    def _wanted(self) -> frozenset[str]:
        """The topics some client watches."""
        return frozenset(topic for topic, clients in self.watchers.items() if clients)

    def wanted(self) -> frozenset[str]:
        """What the caller need ``put`` (the rest goes to nobody): the topics a client
        watches, and the announcements and trial events a late joiner is sent again."""
        with self.lock:
            return self._wanted() | {t for t in KEPT_TOPICS if t in self.channels}

    def status(self) -> dict[str, int]:
        """Clients watching anything, and their subscriptions in all."""
        with self.lock:
            clients = set().union(*self.watchers.values()) if self.watchers else set()
            return {"clients": len(clients),
                    "subscriptions": sum(len(c) for c in self.watchers.values())}

    def urls(self, address: str) -> tuple[str, str]:
        host = "127.0.0.1" if address in ("0.0.0.0", "") else address
        return f"ws://{host}:{self.port}", f"http://{host}:{self.http_port}/"

    def close(self) -> None:
        self.closed.set()
        self.worker.shutdown(wait=False, cancel_futures=True)
        for child in list(self.children):
            child.kill()
        self.page.shutdown()
        self.page.server_close()
        self.server.stop()


class PageServer(ThreadingHTTPServer):
    """The page's files and ``/config.json`` (the WebSocket port), in a daemon thread."""

    daemon_threads = True

    def __init__(self, address: str, port: int, ws_port: int):
        directory, config = page_directory(), json.dumps({"ws_port": ws_port}).encode()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                path = self.path.split("?", 1)[0]
                if path == "/config.json":
                    body, kind = config, "application/json"
                elif path in PAGE_FILES:
                    name, kind = PAGE_FILES[path]
                    body = (directory / name).read_bytes()
                else:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):  # no line per request
                pass

        super().__init__((address, port), Handler)
        threading.Thread(target=self.serve_forever, name="live_page", daemon=True).start()
