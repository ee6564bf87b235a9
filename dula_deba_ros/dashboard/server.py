"""The dashboard's web server (aiohttp, in a thread of its own): one page, one WebSocket.

Routes: ``GET /`` the page (HTML with its CSS and JavaScript inlined from ``static/``) and
``GET /ws`` the WebSocket of live frames. Nothing else is served: no file, no shell, no
route that changes anything; what a client sends on the WebSocket closes its connection.

Frames: the owner calls :meth:`DashboardServer.notify` (any thread) when new data arrives;
the server then calls the owner's ``snapshot()`` at most once per slot of ``1 / max_rate_hz``
(:func:`slot_wait`; in the server's thread), encodes the dict as JSON once, and offers the
text to every client, each sent at most once per slot as well.
A client holds only the newest frame it has not sent yet (:class:`Client`): a frame
replaced before it went out is dropped, never queued, so a slow client gets fresh frames at
its own pace and never slows the others.

Security (:class:`DashboardConfig`): bound to ``127.0.0.1`` by default. Any other address
needs a token (the ``token`` option, or one made at start and printed with the address);
a token, once set, is required for the page and the WebSocket alike (``?token=``; compared
in constant time). On loopback the ``Host`` header must name a loopback host (no DNS
rebinding), and a WebSocket whose ``Origin`` is another site is refused.

Bad clients: data sent by a client (text, binary, a malformed frame) closes its connection
(1008); one that does not answer pings within ``heartbeat_s``, or whose send has been stuck
``send_timeout_s``, or whose unsent bytes pass ``max_buffer_bytes`` is cut off; past
``max_clients`` sockets in all, or ``max_clients_per_address`` from one address, a new
WebSocket is refused with 503. :meth:`DashboardServer.stats` counts each.
"""
import asyncio
from dataclasses import dataclass, field
import hmac
import ipaddress
import json
import logging
import pathlib
import secrets
import threading
import time
from typing import Callable, Optional
from urllib.parse import urlsplit

from aiohttp import web, WSMsgType

from dula_deba_ros.exceptions import check_positive, ConfigError

_LOG = logging.getLogger(__name__)
STATIC_DIR = pathlib.Path(__file__).resolve().parent / 'static'
MAX_RATE_HZ = 30.0
_CSP = ("default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; "
        "connect-src 'self'; img-src data:; base-uri 'none'; form-action 'none'; "
        "frame-ancestors 'none'")


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is on the loopback interface."""
    if host.lower() in ('localhost', 'localhost.'):
        return True
    try:
        return ipaddress.ip_address(host.strip('[]')).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class DashboardConfig:
    """Where and how the dashboard serves; validated here.

    Attributes:
        host: Address to bind; a non-loopback one requires a token.
        port: TCP port; 0 picks a free one.
        token: Required for the page and the WebSocket when set; empty on a non-loopback
            ``host``: :func:`make_config` makes one.
        max_rate_hz: Most frames per second to a client, at most 30.
        max_clients: Most WebSockets open at once.
        max_clients_per_address: Most WebSockets open at once from one client address.
        heartbeat_s: Ping interval; a client that does not answer in half of it is closed.
        send_timeout_s: Longest a send may be stuck before the client is closed, s.
        max_buffer_bytes: Most unsent bytes a client may hold before it is closed.
    """

    host: str = '127.0.0.1'
    port: int = 8765
    token: str = ''
    max_rate_hz: float = MAX_RATE_HZ
    max_clients: int = 32
    max_clients_per_address: int = 8
    heartbeat_s: float = 5.0
    send_timeout_s: float = 2.0
    max_buffer_bytes: int = 1 << 20

    def __post_init__(self):
        """Check every value."""
        if not self.host:
            raise ConfigError('parameter host must not be empty')
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise ConfigError(f'parameter port must be 0..65535, got {self.port!r}')
        if not is_loopback(self.host) and not self.token:
            raise ConfigError(f'host {self.host} is not loopback: a token is required')
        if not 0 < self.max_rate_hz <= MAX_RATE_HZ:
            raise ConfigError(f'parameter max_rate_hz must be in (0, {MAX_RATE_HZ:g}], got '
                              f'{self.max_rate_hz}')
        for name in ('max_clients', 'max_clients_per_address', 'max_buffer_bytes'):
            if not getattr(self, name) >= 1:
                raise ConfigError(f'parameter {name} must be >= 1, got {getattr(self, name)}')
        for name in ('heartbeat_s', 'send_timeout_s'):
            check_positive(f'parameter {name}', getattr(self, name))


def make_config(**values) -> DashboardConfig:
    """A :class:`DashboardConfig`, with a fresh random token where the host needs one."""
    host = values.get('host', DashboardConfig.host)
    if not values.get('token') and not is_loopback(host):
        values['token'] = secrets.token_urlsafe(18)
    return DashboardConfig(**values)


def slot_wait(now_s: float, period_s: float, last_slot: int) -> tuple:
    """When an event at ``now_s`` may happen: at most one per slot ``[k, k + 1) * period_s``.

    The slots are a fixed grid of ``time.monotonic()`` (the loop's clock), so an event that
    came late does not push the later ones back: a pace measured from the last event drifts
    behind a producer paced on the same period (the dashboard node's wake-ups, on this grid)
    by the worst delay seen, and then shows data that much older.

    Returns:
        ``(wait_s, slot)``: how long to wait (0: now) and the slot taken.
    """
    slot = max(int(now_s // period_s), last_slot + 1)
    return max(0.0, slot * period_s - now_s), slot


@dataclass(eq=False)
class Client:
    """One WebSocket client and its outbox: the newest frame not sent yet, nothing older.

    Attributes:
        reason: Why the server closed it: ``'garbage'``, ``'slow'`` or ``''``.
        stopping: Set when its handler ends: the sender stops.
        sent: Frames taken for sending.
        dropped: Frames replaced by a newer one before they were taken.
    """

    ws: Optional[web.WebSocketResponse] = None
    address: str = ''
    transport: object = None
    reason: str = ''
    stopping: bool = False
    sent: int = 0
    dropped: int = 0
    _text: Optional[str] = None
    _ready: asyncio.Event = field(default_factory=asyncio.Event)

    def offer(self, text: str) -> None:
        """Put ``text`` in the outbox, dropping a frame still waiting there."""
        if self._text is not None:
            self.dropped += 1
        self._text = text
        self._ready.set()

    async def wait(self) -> None:
        """Wait until a frame is waiting (without taking it)."""
        while self._text is None:
            self._ready.clear()
            await self._ready.wait()

    def take(self) -> Optional[str]:
        """Take the newest frame, or None if there is none."""
        text, self._text = self._text, None
        if text is not None:
            self.sent += 1
        return text


class DashboardServer:
    """The web server, run in a daemon thread with its own event loop.

    Args:
        config: Address, token and limits.
        snapshot: Called (in the server's thread) for the newest frame, a JSON-able dict, or
            None when there is nothing to show yet.
    """

    def __init__(self, config: DashboardConfig, snapshot: Callable[[], Optional[dict]]):
        """Prepare the page; nothing listens until :meth:`start`."""
        self.config = config
        self._snapshot = snapshot
        # The page: static/index.html with dashboard.css and dashboard.js inlined.
        page = (STATIC_DIR / 'index.html').read_text()
        for marker, name in (('CSS', 'dashboard.css'), ('JS', 'dashboard.js')):
            page = page.replace(f'/*DASHBOARD_{marker}*/', (STATIC_DIR / name).read_text())
        self._page = page.encode()
        self._loop: Optional[asyncio.AbstractEventLoop] = None
        self._thread: Optional[threading.Thread] = None
        self._runner: Optional[web.AppRunner] = None
        self._clients: set = set()
        self._latest_text: Optional[str] = None
        self._dirty: Optional[asyncio.Event] = None
        self._notified = False
        self.port: Optional[int] = None
        self.counts = {'frames': 0, 'sent': 0, 'dropped': 0, 'refused': 0,
                       'bad_token': 0, 'closed_garbage': 0, 'closed_slow': 0,
                       'snapshot_errors': 0}

    # -- life cycle (any thread) -----------------------------------------------------------

    def start(self, timeout_s: float = 10.0) -> str:
        """Bind and serve; return the page's URL (with the token, if any).

        Raises:
            ConfigError: The address cannot be bound (in use, not this machine's).
        """
        self._dirty = asyncio.Event()  # before the loop: notify() may use it from then on
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True,
                                        name='dashboard-server')
        self._thread.start()
        future = asyncio.run_coroutine_threadsafe(self._start(), self._loop)
        try:
            future.result(timeout_s)
        except OSError as error:
            self.stop()
            raise ConfigError(f'cannot serve on {self.config.host}:{self.config.port}: '
                              f'{error.strerror or error}') from None
        return self.url

    @property
    def url(self) -> str:
        """The page's address, with ``?token=`` when a token is set."""
        host = self.config.host
        shown = f'[{host}]' if ':' in host else host
        query = f'/?token={self.config.token}' if self.config.token else '/'
        return f'http://{shown}:{self.port}{query}'

    def notify(self) -> None:
        """Say that new data is there (thread safe; cheap when called often)."""
        if self._notified or self._loop is None:
            return
        self._notified = True
        try:
            self._loop.call_soon_threadsafe(self._dirty.set)
        except RuntimeError:  # the loop is closed: the server has stopped
            pass

    def stats(self) -> dict:
        """Counters and the open connections (a copy; read from any thread)."""
        return dict(self.counts, clients=len(self._clients))

    def stop(self) -> None:
        """Close every connection, stop the loop and join its thread."""
        if self._loop is None:
            return
        if self._runner is not None and self._loop.is_running():
            future = asyncio.run_coroutine_threadsafe(self._stop(), self._loop)
            try:
                future.result(5.0)
            except Exception as error:  # noqa: B902 - closing down: log, go on
                _LOG.warning('dashboard did not close cleanly: %s', error)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5.0)
        self._loop.close()
        self._loop = None

    # -- in the server's loop ----------------------------------------------------------------

    async def _start(self) -> None:
        app = web.Application(client_max_size=1024)
        app.router.add_get('/', self._on_page)
        app.router.add_get('/ws', self._on_socket)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False,
                                     shutdown_timeout=1.0)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.config.host, self.config.port,
                           reuse_address=True)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]
        self._broadcaster = asyncio.get_running_loop().create_task(self._broadcast())

    async def _stop(self) -> None:
        self._broadcaster.cancel()
        for client in list(self._clients):
            client.transport.abort()
        await self._runner.cleanup()

    async def _broadcast(self) -> None:
        """Build a frame when notified, at most ``max_rate_hz`` times a second."""
        loop = asyncio.get_running_loop()
        period_s, slot = 1.0 / self.config.max_rate_hz, -1
        while True:
            await self._dirty.wait()
            wait_s, slot = slot_wait(loop.time(), period_s, slot)
            if wait_s > 0:
                await asyncio.sleep(wait_s)
            self._dirty.clear()
            self._notified = False  # news from now on makes the next frame
            try:
                frame = self._snapshot()
            except Exception:  # noqa: B902 - a bad message must not stop the dashboard
                self.counts['snapshot_errors'] += 1
                _LOG.exception('dashboard frame not built')
                continue
            if frame is None:
                continue
            frame['sent_ms'] = time.time() * 1e3
            text = json.dumps(frame, separators=(',', ':'), allow_nan=False)
            self._latest_text = text
            self.counts['frames'] += 1
            for client in self._clients:
                client.offer(text)

    def _authorized(self, request: web.Request) -> bool:
        token = self.config.token
        given = request.query.get('token', '')
        ok = not token or hmac.compare_digest(given.encode(), token.encode())
        if ok and is_loopback(self.config.host):
            ok = is_loopback(urlsplit(f'//{request.host}').hostname or '')
        if not ok:
            self.counts['bad_token'] += 1
        return ok

    async def _on_page(self, request: web.Request) -> web.Response:
        if not self._authorized(request):
            return web.Response(status=403, text='forbidden: a valid token is required\n')
        return web.Response(body=self._page, content_type='text/html', charset='utf-8',
                            headers={'Content-Security-Policy': _CSP,
                                     'X-Content-Type-Options': 'nosniff',
                                     'Referrer-Policy': 'no-referrer',
                                     'Cache-Control': 'no-store'})

    async def _on_socket(self, request: web.Request):
        origin = request.headers.get('Origin')  # another site's page may not connect
        if not self._authorized(request) or (origin is not None
                                             and urlsplit(origin).netloc != request.host):
            return web.Response(status=403, text='forbidden\n')
        address = request.remote or ''
        same = sum(1 for c in self._clients if c.address == address)
        if (len(self._clients) >= self.config.max_clients
                or same >= self.config.max_clients_per_address):
            self.counts['refused'] += 1
            return web.Response(status=503, text='too many connections\n')
        ws = web.WebSocketResponse(heartbeat=self.config.heartbeat_s, max_msg_size=1024,
                                   timeout=1.0, compress=False)
        await ws.prepare(request)
        client = Client(ws=ws, address=address, transport=request.transport)
        self._clients.add(client)
        if self._latest_text is not None:
            client.offer(self._latest_text)
        sender = asyncio.get_running_loop().create_task(self._send(client))
        try:
            async for msg in ws:
                if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY, WSMsgType.ERROR):
                    break
            if not client.reason:
                if isinstance(ws.exception(), asyncio.TimeoutError):
                    client.reason = 'slow'  # no pong within the heartbeat
                elif ws.exception() is not None or not ws.closed:
                    client.reason = 'garbage'  # sent data, or a malformed frame
        finally:
            # The flag, not the cancel alone, ends the sender: asyncio.wait_for (Python < 3.12)
            # swallows a cancel that lands as the send completes, and a sender that lived on
            # would hold this handler in the wait below, never closing a garbage sender.
            client.stopping = True
            sender.cancel()
            await asyncio.wait((sender,), timeout=1.0)
            if sender.done() and not sender.cancelled() and sender.exception() is not None:
                _LOG.warning('dashboard sender failed: %s', sender.exception())
            self._clients.discard(client)
            self.counts['sent'] += client.sent
            self.counts['dropped'] += client.dropped
            if client.reason:
                self.counts[f'closed_{client.reason}'] += 1
            if client.reason == 'garbage' and not ws.closed:
                try:
                    await asyncio.wait_for(ws.close(code=1008, message=b'read-only'), 1.0)
                except (asyncio.TimeoutError, ConnectionError):
                    pass
            if client.transport is not None:
                client.transport.abort()
        return ws

    async def _send(self, client: Client) -> None:
        """Send the client's newest frame, at most ``max_rate_hz`` a second, until closed."""
        loop = asyncio.get_running_loop()
        period_s, slot = 1.0 / self.config.max_rate_hz, -1
        config = self.config
        while not (client.stopping or client.ws.closed):
            await client.wait()
            wait_s, slot = slot_wait(loop.time(), period_s, slot)
            if wait_s > 0:
                await asyncio.sleep(wait_s)
            if client.stopping:
                return
            # The newest frame, which may have come in while waiting.
            text = client.take()
            buffered = client.transport.get_write_buffer_size() if client.transport else 0
            try:
                if buffered > config.max_buffer_bytes:
                    raise asyncio.TimeoutError
                await asyncio.wait_for(client.ws.send_str(text), config.send_timeout_s)
            except asyncio.TimeoutError:
                client.reason = 'slow'
                if client.transport is not None:
                    client.transport.abort()
                return
            except ConnectionError:
                return
