"""ament_flake8 over the whole repository (package, benchmarks, tests, setup.py)."""
import pathlib

from ament_flake8.main import main_with_errors
import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    """Check code style with ament_flake8 and the repository's ``[flake8]`` configuration.

    ``setup.cfg`` holds ament_flake8's own settings plus ``application-import-names`` and the
    excluded build trees; folders starting with ``.`` or ``_`` (``.venv``) are always skipped.
    """
    monkeypatch.chdir(REPO_ROOT)
    rc, errors = main_with_errors(argv=['--config', 'setup.cfg'])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
