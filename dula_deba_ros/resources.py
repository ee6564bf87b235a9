"""Where the package's shipped files are: the source tree, else the ament share directory."""
import pathlib

from dula_deba_ros.exceptions import InputFileError

PACKAGE_NAME = 'dula_deba_ros'
SOURCE_ROOT = pathlib.Path(__file__).resolve().parents[1]


def share_file(*parts: str) -> pathlib.Path:
    """Return the path of a shipped file given by its parts, such as ``models``, ``dula.pt``.

    The source checkout (an editable install or a test run) wins over the installed
    ``share/dula_deba_ros`` of an ament prefix (``colcon build``, a non-editable install).

    Raises:
        InputFileError: Neither place has the file.
    """
    source = SOURCE_ROOT.joinpath(*parts)
    if source.is_file() and (SOURCE_ROOT / 'package.xml').is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        share = pathlib.Path(get_package_share_directory(PACKAGE_NAME)).joinpath(*parts)
    except (ImportError, LookupError, ValueError) as error:
        raise InputFileError(str(source), f'not in the source tree, and no ament share '
                                          f'directory of {PACKAGE_NAME}: {error}') from None
    if not share.is_file():
        raise InputFileError(str(share), 'not installed')
    return share
