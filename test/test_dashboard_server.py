"""The dashboard's web server alone (no ROS): page, WebSocket, decimation, security, bad clients.

A feeder thread says "new data" 100 times a second, as the node does at 100 Hz of input; the
server's snapshot is a counter. Bad clients come from other loopback addresses (127.0.0.2,
127.0.0.3), so the per-address limit tells them from the good client on 127.0.0.1.
"""
import asyncio
import base64
import json
import os
import re
import socket
import threading
import time

import aiohttp
import pytest

from dula_deba_ros.dashboard.server import (
    Client, DashboardConfig, DashboardServer, make_config, slot_wait)
from dula_deba_ros.exceptions import ConfigError


class Feeder:
    """A server fed at ``rate_hz`` with frames ``{'stamp_ns': n}``."""

    def __init__(self, rate_hz=100.0, **config):
        """Start the server on a free port and the feeder thread."""
        self.count = 0
        self.server = DashboardServer(DashboardConfig(port=0, **config), self.snapshot)
        self.url = self.server.start()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(1.0 / rate_hz,), daemon=True)
        self._thread.start()

    def snapshot(self):
        """The frame: the count of notifications so far."""
        return {'stamp_ns': self.count}

    def _run(self, period_s):
        while not self._stop.wait(period_s):
            self.count += 1
            self.server.notify()

    def close(self):
        """Stop the feeder and the server."""
        self._stop.set()
        self._thread.join()
        self.server.stop()


@pytest.fixture
def feeder():
    made = []

    def make(**config):
        made.append(Feeder(**config))
        return made[-1]
    yield make
    for each in made:
        each.close()


async def _receive_for(ws, duration_s):
    """Frames received over ``duration_s``."""
    got, deadline = [], time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            msg = await asyncio.wait_for(ws.receive(), left)
        except asyncio.TimeoutError:
            break
        if msg.type != aiohttp.WSMsgType.TEXT:
            break
        got.append(json.loads(msg.data))
    return got


def test_page_and_frames_at_most_30_per_second(feeder):
    """The page is served with a strict CSP; 100 Hz of data reach a client as <= 30 frames/s."""
    f = feeder()
    base = f'http://127.0.0.1:{f.server.port}'

    async def check():
        async with aiohttp.ClientSession() as session:
            async with session.get(base + '/') as page:
                assert page.status == 200
                text = await page.text()
                assert "default-src 'none'" in page.headers['Content-Security-Policy']
            assert 'id="score-rula"' in text and 'new WebSocket' in text
            # Nothing from elsewhere (no CDN): no script or style source, no other URL.
            assert 'src=' not in text and '<link' not in text
            assert set(re.findall(r'https?://[^\'"\s]+', text)) == {'http://www.w3.org/2000/svg'}
            for path, method in (('/dashboard.js', 'GET'), ('/../setup.py', 'GET'),
                                 ('/', 'POST'), ('/ws', 'POST')):
                async with session.request(method, base + path) as other:
                    assert other.status in (404, 405), (method, path)
            async with session.ws_connect(base + '/ws') as ws:
                frames = await _receive_for(ws, 2.0)
        return frames
    frames = asyncio.run(check())
    stamps = [frame['stamp_ns'] for frame in frames]
    # At most 30 a second; at least a third of that on a busy two-core machine.
    assert 20 <= len(frames) <= 2.0 * 30 + 2, len(frames)
    assert stamps == sorted(stamps) and len(set(stamps)) >= 20
    # Stale frames are dropped, not queued: the last frame is recent data (< 0.3 s old).
    assert f.count - stamps[-1] <= 30


def test_latest_frame_keeps_only_the_newest():
    """Frames offered while a client is busy replace each other; only the newest goes out."""
    async def check():
        outbox = Client()
        for n in range(10):
            outbox.offer(str(n))
        await asyncio.wait_for(outbox.wait(), 1.0)
        return outbox.take(), outbox.take(), outbox.sent, outbox.dropped
    assert asyncio.run(check()) == ('9', None, 1, 9)


def test_frames_are_paced_on_a_fixed_grid():
    """One frame per slot of the period; a late frame does not push the next ones back."""
    period_s, slot = 0.1, -1
    wait_s, slot = slot_wait(0.15, period_s, slot)  # late in slot 1: at once
    assert (wait_s, slot) == (0.0, 1)
    wait_s, slot = slot_wait(0.2, period_s, slot)  # slot 2 starts: at once, not at 0.25
    assert (wait_s, slot) == (0.0, 2)
    wait_s, slot = slot_wait(0.21, period_s, slot)  # slot 2 taken: wait for slot 3
    assert slot == 3 and abs(wait_s - 0.09) < 1e-9
    wait_s, slot = slot_wait(0.95, period_s, slot)  # after a pause: at once
    assert (wait_s, slot) == (0.0, 9)


def test_token_guards_the_page_and_the_socket(feeder):
    """With a token, a missing or wrong one gets 403 and no data; the right one gets frames."""
    f = feeder(token='s3cret-token')
    base = f'http://127.0.0.1:{f.server.port}'
    assert f.url == base + '/?token=s3cret-token'

    async def check():
        async with aiohttp.ClientSession() as session:
            for query in ('', '?token=wrong', '?token=s3cret-tokenX'):
                async with session.get(base + '/' + query) as page:
                    assert page.status == 403
                    assert 'score' not in await page.text()
                with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                    await session.ws_connect(base + '/ws' + query)
                assert refused.value.status == 403
            async with session.get(base + '/?token=s3cret-token') as page:
                assert page.status == 200
            async with session.ws_connect(base + '/ws?token=s3cret-token') as ws:
                return await _receive_for(ws, 0.5)
    assert asyncio.run(check())
    assert f.server.stats()['bad_token'] == 6


def test_other_addresses_need_a_token_and_hosts_are_checked(feeder):
    """A non-loopback bind without a token is refused; foreign Host and Origin get 403."""
    with pytest.raises(ConfigError, match='token'):
        DashboardConfig(host='0.0.0.0')
    assert len(make_config(host='0.0.0.0').token) >= 20
    assert make_config(host='127.0.0.1').token == ''
    with pytest.raises(ConfigError, match='max_rate_hz'):
        DashboardConfig(max_rate_hz=60.0)
    f = feeder()
    base = f'http://127.0.0.1:{f.server.port}'

    async def check():
        async with aiohttp.ClientSession() as session:
            async with session.get(base + '/', headers={'Host': 'attacker.example'}) as page:
                assert page.status == 403
            with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
                await session.ws_connect(base + '/ws',
                                         headers={'Origin': 'http://attacker.example'})
            assert refused.value.status == 403
            async with session.ws_connect(base + '/ws', headers={
                    'Origin': f'http://127.0.0.1:{f.server.port}'}) as ws:
                return await _receive_for(ws, 0.3)
    assert asyncio.run(check())


async def _until_closed(ws, what, max_frames=60, timeout_s=5.0):
    """Read ``ws`` until the server closes it; fail if it sends ``max_frames`` frames first."""
    ends = (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR)
    for _ in range(max_frames):
        try:
            msg = await asyncio.wait_for(ws.receive(), timeout_s)
        except asyncio.TimeoutError:
            pytest.fail(f'{what}: neither closed nor sent anything in {timeout_s} s')
        if msg.type in ends:
            return ws.close_code
    pytest.fail(f'{what}: still open after {max_frames} frames (not closed by the server)')


def _good_client_rate(port, duration_s, attack, attack_timeout_s=20.0):
    """Frames/s of a client on 127.0.0.1 while ``attack(port)`` (a coroutine) runs."""
    async def run():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(f'http://127.0.0.1:{port}/ws') as ws:
                await _receive_for(ws, 0.3)
                attacking = asyncio.ensure_future(attack(port))
                frames = await _receive_for(ws, duration_s)
                try:
                    result = await asyncio.wait_for(attacking, attack_timeout_s)
                except asyncio.TimeoutError:
                    pytest.fail(f'the attack did not end in {attack_timeout_s} s')
                assert not ws.closed
        return len(frames) / duration_s, result
    return asyncio.run(run())


def test_garbage_senders_are_closed_and_others_not_slowed(feeder):
    """Text, binary, oversized frames and raw junk close that connection only."""
    f = feeder()

    async def attack(port):
        codes = []
        connector = aiohttp.TCPConnector(local_addr=('127.0.0.2', 0))
        async with aiohttp.ClientSession(connector=connector) as session:
            for send in ('send_str', 'send_bytes'):
                async with session.ws_connect(f'http://127.0.0.1:{port}/ws') as ws:
                    await getattr(ws, send)('x' * 10 if send == 'send_str' else os.urandom(10))
                    codes.append(await _until_closed(ws, f'a client after {send}'))
            async with session.ws_connect(f'http://127.0.0.1:{port}/ws') as ws:
                await ws.send_str('y' * 100_000)
                codes.append(await _until_closed(ws, 'a client after 100 kB of text'))
        reader, writer = await asyncio.open_connection('127.0.0.1', port,
                                                       local_addr=('127.0.0.2', 0))
        writer.write(os.urandom(4096))
        answer = await asyncio.wait_for(reader.read(), 5.0)
        writer.close()
        return codes, answer
    rate, (codes, answer) = _good_client_rate(f.server.port, 1.5, attack)
    # The oversized one is cut mid-message: the server's reset of a socket with unread bytes
    # can discard its close frame (1009) before the client reads it, hence 1006 too.
    assert codes[:2] == [1008, 1008] and codes[2] in (1006, 1008, 1009), codes
    assert answer.split(b' ')[1] == b'400' or answer == b''
    assert rate >= 12, rate
    stats = f.server.stats()
    # The good client stayed open throughout (checked in _good_client_rate); it has closed
    # by now, so the server's client count is not asserted here (0 or 1, a race).
    assert stats['closed_garbage'] == 3


def test_a_sender_whose_cancel_was_swallowed_still_stops():
    """A sender told to stop ends at its next frame even if its cancel never arrived.

    ``asyncio.wait_for`` (Python < 3.12) loses a cancel that lands as the send completes; the
    socket's handler then waited on the sender forever and never closed a garbage sender.
    """
    class FakeSocket:
        closed = False

        def __init__(self):
            self.texts = []

        async def send_str(self, text):
            self.texts.append(text)

    async def check():
        server = DashboardServer(DashboardConfig(port=0), dict)
        ws = FakeSocket()
        client = Client(ws=ws, address='127.0.0.2')
        sender = asyncio.get_running_loop().create_task(server._send(client))
        client.offer('a')
        for _ in range(100):
            if ws.texts:
                break
            await asyncio.sleep(0.01)
        client.stopping = True  # as the handler does; its cancel is "lost": not sent at all
        client.offer('b')
        try:
            await asyncio.wait_for(asyncio.shield(sender), 2.0)
        except asyncio.TimeoutError:
            sender.cancel()
            pytest.fail(f'the sender went on after being told to stop: sent {ws.texts}')
        return ws.texts
    assert asyncio.run(check()) == ['a']


def test_a_hundred_sockets_are_refused_past_the_limit(feeder):
    """100 sockets from one address: 8 open, 92 refused (503); the other client keeps up."""
    f = feeder(max_clients_per_address=8)

    async def attack(port):
        connector = aiohttp.TCPConnector(local_addr=('127.0.0.2', 0), limit=0)
        statuses, sockets = [], []
        async with aiohttp.ClientSession(connector=connector) as session:
            async def one():
                try:
                    sockets.append(await session.ws_connect(f'http://127.0.0.1:{port}/ws'))
                    statuses.append(101)
                except aiohttp.WSServerHandshakeError as error:
                    statuses.append(error.status)
            await asyncio.gather(*(one() for _ in range(100)))
            open_now = f.server.stats()['clients']
            for ws in sockets:
                await ws.close()
        return statuses, open_now
    rate, (statuses, open_now) = _good_client_rate(f.server.port, 2.0, attack)
    assert statuses.count(101) == 8 and statuses.count(503) == 92
    assert open_now == 9
    assert rate >= 12, rate
    assert f.server.stats()['refused'] == 92


def test_a_client_that_never_reads_is_cut_off(feeder):
    """No pong (it never reads) within the heartbeat: closed; the good client keeps up."""
    f = feeder(heartbeat_s=0.6)

    async def attack(port):
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.bind(('127.0.0.3', 0))
        sock.connect(('127.0.0.1', port))
        key = base64.b64encode(os.urandom(16)).decode()
        sock.sendall((f'GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
                      f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                      'Sec-WebSocket-Version: 13\r\n\r\n').encode())
        deadline = time.monotonic() + 5.0
        while f.server.stats()['closed_slow'] == 0 and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        closed_after_s = 5.0 - (deadline - time.monotonic())
        sock.close()
        return closed_after_s
    rate, closed_after_s = _good_client_rate(f.server.port, 2.5, attack)
    assert closed_after_s < 2.5, closed_after_s
    assert f.server.stats()['closed_slow'] == 1
    assert rate >= 12, rate
