"""
Result files written whole or not at all, and output directories checked before a run.

Every result a tool writes (``run_scenario``'s CSV, summary and figure, ``sweep``'s CSV,
JSON and heat map) goes to ``NAME.partial`` first and is renamed when complete, so a full disk
or a crash leaves the file whole or not there, never half of it. The output directory is
checked before any run, so that a run is not computed only to be lost.
"""

import contextlib
import os
from pathlib import Path
from typing import Callable, Iterable, Optional

# One home for the partial file's name: the results file the nodes also write uses it.
from direct_str_ros.offline.results_file import partial_path

__all__ = ['directory_problem', 'file_problem', 'output_taken', 'partial_path',
           'write_atomically']


def directory_problem(directory: Path) -> Optional[str]:
    """
    Create the output directory if needed; say why results cannot go there, if they cannot.

    :param directory: the output directory
    :return: a one-line reason naming ``--output-dir``, or None if it is usable
    """
    if directory.exists() and not directory.is_dir():
        return f'--output-dir {directory}: not a directory'
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f'--output-dir {directory}: cannot create it: {error.strerror}'
    if not os.access(directory, os.W_OK | os.X_OK):
        return f'--output-dir {directory}: not writable'
    return None


def file_problem(path: Path, label: str) -> Optional[str]:
    """
    Say why a file cannot be written where it is named, if it cannot (nothing is created).

    :param path: the file
    :param label: what names it on the command line, e.g. ``--output``
    :return: a one-line reason naming ``label`` and the path, or None if it can be written
    """
    parent = path.parent
    if path.is_dir():
        return f'{label} {path}: is a directory'
    if not parent.is_dir():
        what = 'is not a directory' if parent.exists() else 'does not exist'
        return f'{label} {path}: its directory {parent} {what}'
    if path.exists() and not path.is_file():  # a device, a pipe: the rename would replace it
        return f'{label} {path}: not a regular file (results are written whole, then renamed)'
    if not os.access(parent, os.W_OK | os.X_OK) or \
            (path.exists() and not os.access(path, os.W_OK)):
        return f'{label} {path}: not writable'
    return None


def output_taken(path: Path, outputs: Iterable[Path]) -> Optional[Path]:
    """
    Return the output (or its ``NAME.partial``) that ``path`` is, if it is one.

    :param path: a path named for something else, e.g. a bag directory
    :param outputs: the files a tool writes
    :return: the output or partial file ``path`` would take the place of, or None
    """
    where = path.absolute().resolve()
    for output in outputs:
        for taken in (output, partial_path(output)):
            if taken.absolute().resolve() == where:
                return taken
    return None


def write_atomically(path: Path, write: Callable[[Path], Optional[bool]]) -> bool:
    """
    Write a file as ``NAME.partial`` and rename it: ``path`` is whole or not there.

    :param path: the file
    :param write: writes the file at the path it is given; may return False when there is
        nothing to write (then nothing is renamed)
    :return: False if there was nothing to write
    :raises OSError: naming ``path``, if it cannot be written (the partial file removed)
    """
    partial = partial_path(path)
    try:
        if write(partial) is False:
            return False
        os.replace(partial, path)
    except OSError as error:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)
        if error.errno is None:
            raise
        raise OSError(error.errno, error.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)
        raise
    return True
