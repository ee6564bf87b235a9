"""The dashboard in a real browser: headless Chromium shows what the monitor publishes.

The monitor and the dashboard run as their own processes; this test publishes a scripted
posture sequence on ``human/joint_states``, records every assessment the monitor publishes,
and reads the rendered page over CDP: the four scores and their level words must equal the
published ones for the stamp the page shows, and the raised right arm must be drawn red. A
screenshot goes to ``out/dashboard_browser.png``. A wrong token gets a 403 page and a
WebSocket that delivers nothing.
"""
import json
import pathlib
import re

from browser_harness import Chromium
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from ros_harness import NodeProcess, Peer, subprocess_env
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.kinematics.skeleton import RISK_COLORS, SEGMENT_NAMES

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
NAMESPACE = '/dashboard_browser_test'
TOKEN = 'browser-test-token'
START_TIMEOUT_S = 60.0
# The scripted sequence: (name, {joint: degrees}).
SEQUENCE = (
    ('neutral', {'right_elbow_flexion': 80, 'left_elbow_flexion': 80}),
    ('right arm raised', {'right_shoulder_flexion': 120, 'right_shoulder_abduction': 60,
                          'right_elbow_flexion': 80, 'left_elbow_flexion': 80}),
    ('bent over', {'trunk_flexion': 70, 'neck_flexion': 30, 'right_elbow_flexion': 30,
                   'left_elbow_flexion': 30, 'right_wrist_flexion': 30}),
)
SHOWN_JS = """JSON.stringify(Object.fromEntries(['rula', 'reba', 'dula', 'deba'].map((m) => [m, {
  score: document.getElementById('score-' + m).textContent,
  level: document.getElementById('level-' + m).textContent,
  stamp: document.getElementById('card-' + m).dataset.stamp,
  risk: document.getElementById('card-' + m).className}])))"""


def _posture(degrees: dict) -> np.ndarray:
    angles = np.zeros(NUM_JOINTS)
    for name, value in degrees.items():
        angles[JOINT_INDEX[name]] = np.deg2rad(value)
    return angles


def _hex(rgba) -> str:
    return '#' + ''.join(f'{int(round(v * 255)):02x}' for v in rgba[:3])


def _url(process: NodeProcess) -> str:
    found = re.search(r'ergonomics_dashboard: open (\S+)', process.output())
    return found.group(1) if found else ''


@pytest.fixture
def cell(tmp_path):
    """A monitor, a dashboard (with a token), a peer node and a browser."""
    env = subprocess_env()
    monitor = NodeProcess('dula_deba_ros.nodes.ergonomics_monitor', env, tmp_path / 'monitor',
                          {'markers_max_rate_hz': 0.0}, namespace=NAMESPACE)
    dashboard = NodeProcess('dula_deba_ros.nodes.ergonomics_dashboard', env,
                            tmp_path / 'dashboard', {'port': 0, 'token': TOKEN},
                            namespace=NAMESPACE)
    peer = Peer('dashboard_browser_peer', namespace=NAMESPACE)
    browser = None
    try:
        peer.spin_until(lambda: _url(dashboard), START_TIMEOUT_S, 'the dashboard address',
                        dashboard)
        browser = Chromium(size=(1280, 700))
        yield monitor, dashboard, peer, browser
    finally:
        if browser is not None:
            browser.close()
        peer.close()
        assert dashboard.stop() == 0, dashboard.output()
        assert monitor.stop() == 0, monitor.output()


@pytest.fixture
def dashboard_only(tmp_path):
    """A dashboard with a token and a browser, no monitor."""
    dashboard = NodeProcess('dula_deba_ros.nodes.ergonomics_dashboard', subprocess_env(),
                            tmp_path / 'dashboard', {'port': 0, 'token': TOKEN},
                            namespace=NAMESPACE)
    peer = Peer('dashboard_token_peer', namespace=NAMESPACE)
    browser = None
    try:
        peer.spin_until(lambda: _url(dashboard), START_TIMEOUT_S, 'the dashboard address',
                        dashboard)
        browser = Chromium(size=(800, 600))
        yield dashboard, browser
    finally:
        if browser is not None:
            browser.close()
        peer.close()
        assert dashboard.stop() == 0, dashboard.output()


def test_browser_shows_the_published_scores(cell):
    """Every method's score and level word on the page equal the monitor's for that stamp."""
    monitor, dashboard, peer, browser = cell
    published = {}

    def keep(msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        published[stamp] = {s.name.split(': ')[-1]: {kv.key: kv.value for kv in s.values}
                            for s in msg.status}
    peer.node.create_subscription(DiagnosticArray, 'ergonomics/assessment', keep, 100)
    publisher = peer.node.create_publisher(JointState, 'human/joint_states', 10)
    url = _url(dashboard)
    assert url.endswith(f'/?token={TOKEN}') and url.startswith('http://127.0.0.1:')
    tab = browser.open(url)
    peer.spin_until(lambda: publisher.get_subscription_count() > 0, START_TIMEOUT_S,
                    'the monitor subscribing', monitor)
    sequence_number = 0
    for name, degrees in SEQUENCE:
        angles = _posture(degrees)
        first = None
        # Hold the posture until the page shows one of its stamps (discovery, lazy topics).
        for _ in range(400):
            sequence_number += 1
            msg = JointState(name=list(CANONICAL_JOINTS), position=angles.tolist())
            msg.header.stamp = Time(sec=100 + sequence_number // 1000,
                                    nanosec=(sequence_number % 1000) * 1_000_000)
            first = first or (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            publisher.publish(msg)
            peer.spin_for(0.05)
            shown = json.loads(browser.evaluate(SHOWN_JS, tab))
            stamps = {int(v['stamp']) for v in shown.values() if v.get('stamp')}
            if len(stamps) == 1 and min(stamps) >= first and min(stamps) in published:
                break
        else:
            raise AssertionError(f'{name}: the page never showed this posture\n'
                                 f'{dashboard.output()}\n{monitor.output()}')
        (stamp,) = stamps
        for method, on_page in shown.items():
            values = published[stamp][method]
            assert on_page['score'] == values['score'], (name, method)
            key = 'action' if method in ('rula', 'dula') else 'risk'
            assert on_page['level'].startswith(values[key] + ' ('), (name, method)
            assert on_page['level'].endswith(f'level {values[key + "_level"]})')
        if name == 'right arm raised':
            assert published[stamp]['rula']['right.upper_arm'] == '5'
            strokes = browser.wait_for(
                "(() => { const l = [...document.querySelectorAll('#view-front line.body')];"
                " return l.length ? l.map((e) => e.getAttribute('stroke')) : null; })()",
                10.0, tab, 'the body drawn')
            assert len(strokes) == len(SEGMENT_NAMES)
            assert strokes[SEGMENT_NAMES.index('right_upper_arm')] == _hex(RISK_COLORS[3])
            assert strokes[SEGMENT_NAMES.index('left_upper_arm')] == _hex(RISK_COLORS[0])
    out = REPO_ROOT / 'out' / 'dashboard_browser.png'
    assert browser.screenshot(out, tab).stat().st_size > 10_000
    assert dashboard.alive() and monitor.alive()


def test_wrong_token_gets_no_data(dashboard_only):
    """The page answers 403 without the token, and its WebSocket delivers nothing."""
    dashboard, browser = dashboard_only
    base = _url(dashboard).split('?')[0]
    tab = browser.open(base + '?token=wrong')
    text = browser.wait_for('document.readyState === "complete" && document.body.innerText',
                            20.0, tab, 'the refusal page')
    assert 'forbidden' in text
    assert browser.evaluate("document.getElementById('score-rula') === null", tab)
    received = browser.evaluate("""new Promise((resolve) => {
        let count = 0;
        const ws = new WebSocket(location.origin.replace('http', 'ws') + '/ws?token=wrong');
        ws.onmessage = () => { count += 1; };
        ws.onclose = () => resolve('closed after ' + count);
        setTimeout(() => resolve('open after ' + count), 3000);
    })""", tab)
    assert received == 'closed after 0'
