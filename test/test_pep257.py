"""ament_pep257 over the whole repository, Google docstring convention."""
import pathlib

from ament_pep257.main import main
import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]

# Trees that are built or installed, not written (folders starting with '.' or '_' are skipped
# by ament_pep257 itself).
EXCLUDED = ['build', 'install', 'log', 'out', 'data']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    """Check docstrings against the Google convention.

    The ament default convention wants the summary on the second line and numpy-style section
    underlines; the house style is Google docstrings, which pydocstyle's ``google`` convention
    checks, including that every public module, class, function and method has one. Test
    functions are named for what they check and need no docstring (D103 off in ``test/``).
    """
    monkeypatch.chdir(REPO_ROOT)
    rc = main(argv=['.', '--convention', 'google', '--exclude', 'test', *EXCLUDED])
    assert rc == 0, 'Found code style errors / warnings'
    rc = main(argv=['test', '--convention', 'google', '--add-ignore', 'D103'])
    assert rc == 0, 'Found code style errors / warnings in test/'
