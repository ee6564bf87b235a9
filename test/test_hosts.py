"""The cell across two network namespaces (benchmarks/hosts.py): a clean link and 20 % loss.

Needs root, iproute2 and nftables (installed here with apt-get when missing; a failure to do so
fails the test). The two runs go side by side, each in namespaces of its own, which the script
removes even when a run fails.
"""
from concurrent.futures import ThreadPoolExecutor
import importlib.util
import os
import pathlib
import subprocess

import pytest

HOSTS_PATH = pathlib.Path(__file__).resolve().parents[1] / 'benchmarks' / 'hosts.py'


def load_hosts():
    """benchmarks/hosts.py as a module."""
    spec = importlib.util.spec_from_file_location('hosts_benchmark', HOSTS_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def hosts():
    """The script's module, with nftables installed (apt-get) and root checked."""
    assert os.geteuid() == 0, 'the two-host test needs root (network namespaces)'
    module = load_hosts()
    module.ensure_nftables()  # raises, naming the apt-get failure
    return module


def namespaces() -> str:
    """``ip netns list``."""
    return subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout


def test_namespaces_are_removed_when_a_run_fails(hosts):
    tag = f'{os.getpid() % 100000}f'
    with pytest.raises(RuntimeError, match='failed'):
        with hosts.LinkedNamespaces(tag, 20) as pair:
            assert all(name in namespaces() for name in pair.names)
            hosts.sh('ip', 'netns', 'exec', pair.names[0], 'false')
    assert not any(name in namespaces() for name in pair.names)


def test_the_cell_completes_with_feedback_on_a_clean_and_a_lossy_link(hosts):
    def run(loss):
        return hosts.run_cell(loss, tag=f'{os.getpid() % 100000}t{loss}', time_scale=1.0,
                              feedback_period_s=2.0, service_timeout_s=3.0, service_retries=3,
                              task_timeout_s=240.0, domain_id=7 + loss)

    with ThreadPoolExecutor(2) as pool:
        clean, lossy = pool.map(run, (0, 20))
    assert f'dd{os.getpid() % 100000}t' not in namespaces()
    for result in (clean, lossy):
        where = f'{result["loss_percent_each_way"]} % loss: {result}'
        assert result['task_completed'], where
        assert not result['crashed_before_stop'], where
        assert all(status == 0 for status in result['exit_status'].values()), where
        feedback = result['optimizations']
        # Feedback reached the operator: a posture the optimizer published was accepted.
        assert feedback['postures_accepted'] >= 1, where
        assert feedback['asked'] >= max(feedback['answered'], 1), where
        # The far side's bag holds every message bag_record's subscriptions took.
        assert result['bag']['holds_every_received'], where
        assert result['bag']['written'] == sum(result['bag']['received'].values()), where
        for topic, counts in result['scores'].items():
            assert 0 < counts['received'] <= counts['sent'], where
    # On a clean link the service answers. Over 20 % loss a reply can still be lost (say the
    # first call, made before the server's reply writer has matched the client's reader
    # across the lossy link) and the retry outlast a short task: the posture then comes by
    # the optimal_posture topic, as it did in a CI-loaded run here (2 asked, 1 timed out, the
    # retry pending at the task's end, 1 posture accepted). benchmarks/hosts.py counts the
    # answers of each link (docs/hosts.md).
    assert clean['optimizations']['answered'] >= 1, clean
    # On a clean link nothing is lost.
    assert all(c['received'] == c['sent'] for c in clean['scores'].values()), clean
    assert clean['postures']['received'] == clean['postures']['sent'], clean
