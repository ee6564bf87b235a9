"""Headless Chromium driven over the Chrome DevTools Protocol (CDP), for the dashboard tests.

Debian's ``chromium`` is installed with apt-get when ``/usr/bin/chromium`` is missing. The
browser runs with a fresh profile and ``--remote-debugging-port=0``; the port it picks is read
from ``DevToolsActivePort`` in the profile. Each tab is driven over its own CDP WebSocket
(aiohttp, in a thread with its own event loop) with synchronous calls: :meth:`evaluate`,
:meth:`screenshot`.
"""
import asyncio
import base64
import itertools
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import threading
import time

import aiohttp

CHROMIUM = '/usr/bin/chromium'
FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
         '--disable-backgrounding-occluded-windows')


def ensure_chromium() -> str:
    """Install Debian's chromium if it is missing; return its path."""
    if not os.path.exists(CHROMIUM):
        subprocess.run('apt-get update && apt-get install -y chromium', shell=True, check=True,
                       timeout=900, stdout=subprocess.DEVNULL)
    return CHROMIUM


class Chromium:
    """A headless Chromium with one tab per :meth:`open`.

    Args:
        size: Window size, pixels.
    """

    def __init__(self, size=(1280, 720)):
        """Start the browser and the CDP thread."""
        self.profile = tempfile.mkdtemp(prefix='dashboard_chromium_')
        self.process = subprocess.Popen(
            [ensure_chromium(), *FLAGS, f'--user-data-dir={self.profile}',
             f'--window-size={size[0]},{size[1]}', '--remote-debugging-port=0',
             'about:blank'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = pathlib.Path(self.profile) / 'DevToolsActivePort'
        deadline = time.monotonic() + 30.0
        while not (port_file.exists() and port_file.read_text().count('\n') >= 1):
            if time.monotonic() > deadline or self.process.poll() is not None:
                self.close()
                raise RuntimeError('chromium did not start its DevTools server')
            time.sleep(0.05)
        self.port = int(port_file.read_text().split()[0])
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._thread.start()
        self._session = self._call(self._make_session())
        self._tabs = []
        self._ids = itertools.count(1)

    async def _make_session(self):
        return aiohttp.ClientSession()

    def _call(self, coroutine, timeout_s: float = 30.0):
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout_s)

    def open(self, url: str) -> int:
        """Open ``url`` in a new tab; return the tab's index."""
        async def new_tab():
            async with self._session.put(
                    f'http://127.0.0.1:{self.port}/json/new?{url}') as answer:
                target = await answer.json(content_type=None)
            return await self._session.ws_connect(target['webSocketDebuggerUrl'],
                                                  max_msg_size=0)
        self._tabs.append(self._call(new_tab()))
        return len(self._tabs) - 1

    async def _command(self, tab: int, method: str, params: dict):
        ws, number = self._tabs[tab], next(self._ids)
        await ws.send_str(json.dumps({'id': number, 'method': method, 'params': params}))
        while True:
            msg = await ws.receive()
            if msg.type != aiohttp.WSMsgType.TEXT:
                raise RuntimeError(f'CDP socket closed: {msg.type}')
            data = json.loads(msg.data)
            if data.get('id') == number:
                if 'error' in data:
                    raise RuntimeError(f'{method}: {data["error"]}')
                return data['result']

    def command(self, method: str, params: dict = None, tab: int = 0, timeout_s: float = 30.0):
        """Send one CDP command to a tab; return its result."""
        return self._call(self._command(tab, method, params or {}), timeout_s)

    def evaluate(self, expression: str, tab: int = 0, timeout_s: float = 30.0):
        """Evaluate JavaScript in a tab (promises awaited); return its value."""
        result = self.command('Runtime.evaluate', {
            'expression': expression, 'returnByValue': True, 'awaitPromise': True}, tab,
            timeout_s)
        if 'exceptionDetails' in result:
            raise RuntimeError(f'JavaScript error: {result["exceptionDetails"]}')
        return result['result'].get('value')

    def wait_for(self, expression: str, timeout_s: float, tab: int = 0, what: str = ''):
        """Poll ``expression`` until it is truthy; return its value."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = self.evaluate(expression, tab)
            if value:
                return value
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout_s} s waiting for '
                                     f'{what or expression}')
            time.sleep(0.1)

    def screenshot(self, path, tab: int = 0) -> pathlib.Path:
        """Save a PNG of the tab's viewport to ``path``."""
        data = self.command('Page.captureScreenshot', {'format': 'png'}, tab)['data']
        path = pathlib.Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        """Close the tabs, the browser and its profile."""
        if getattr(self, '_loop', None) is not None:
            async def shut():
                for ws in self._tabs:
                    await ws.close()
                await self._session.close()
            try:
                self._call(shut(), 10.0)
            finally:
                self._loop.call_soon_threadsafe(self._loop.stop)
                self._thread.join(5.0)
                self._loop = None
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)
