"""
Learned gains on disk, so that a restarted controller resumes where it was.

The file is JSON: what was learned and the settings it was learned with. For the lesson's law
(``mrac``) the gains ``gain_y``, ``gain_r`` and ``sign_b``, ``gamma_y``, ``gamma_r`` and the
user's ``gain_store_key``, which should name what the controller cannot know, such as the
reference model's ``a_m`` and ``b_m`` (the format of the first version, unchanged: such a
store has no ``law`` entry). For the self-tuner (``law: direct_str``) the estimate
``parameters`` ``[r0, ..., s0, ...]`` and its covariance ``covariance`` (rows of ``P``), with
``law``, ``sign_b``, ``str_order``, ``str_delay``, ``model_denominator_q``, ``observer_q``
and the key: an estimate belongs to one structure and one desired closed loop. It is written
atomically (a temporary file ``.<name>.XXXXXXXX`` in the same directory, fsync, rename), so a
crash leaves either the old file or the new one, never half of one; the new file keeps the
mode of the one it replaces (a new store: 0666 less the umask). Only a regular file of at
most :data:`MAX_STORE_BYTES` is read (opened without blocking, checked on the open file, read
with a bound): a FIFO, a device, a directory or a huge file is refused with
:class:`StoreFileError`. Reading refuses, with the reason, a file that is missing, not JSON,
incomplete, non-finite, of another law, of the wrong shape (a covariance that is not
``2*str_order`` square, symmetric and positive definite) or written with other settings.
:func:`remove_stale_temporaries` removes what an interrupted save left. No rclpy here.
"""

from dataclasses import asdict
import json
import math
import os
from pathlib import Path
import re
import secrets
import stat
import time
from typing import Any, Optional, Sequence, Union

from direct_str_ros.core.controller import GainSettings
from direct_str_ros.core.self_tuning_controller import EstimateSettings, LAW as DIRECT_STR
import numpy as np

FORMAT = 'direct_str_ros controller gains'
VERSION = 1
#: The law a store without a ``law`` entry belongs to (the first version's stores).
MRAC = 'mrac'
#: The largest file read as a gain store (a store of the lesson's law is about 200 bytes, of
#: a self-tuner of order 10 about 10 kB).
MAX_STORE_BYTES = 1 << 20
#: A temporary file of the store older than this (seconds) is left from an interrupted save.
STALE_TEMPORARY_SECONDS = 60.0
#: The characters of a temporary file's suffix (those of :func:`tempfile.mkstemp`).
_SUFFIX_CHARACTERS = 'abcdefghijklmnopqrstuvwxyz0123456789_'
_SUFFIX_LENGTH = 8
#: What a file is, by its ``stat`` type, for the messages.
_FILE_TYPES = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO'),
               (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
               (stat.S_ISSOCK, 'a socket'))

#: What identifies one version of a file: device, inode, size, modification time (ns).
FileIdentity = tuple[int, int, int, int]


class GainStoreError(ValueError):
    """A gain store cannot be used; the message says why."""


class StoreFileError(GainStoreError):
    """
    The path is not a file a gain store can be: not a regular file, too large, unreadable.

    :param path: the store
    :param reason: why, in words
    """

    def __init__(self, path: Path, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f'{path}: {reason}')


#: The settings of either law (each law's core file defines its own; re-exported here).
StoreSettings = Union[GainSettings, EstimateSettings]


def save_gains(path: Path, gain_y: float, gain_r: float,
               settings: GainSettings) -> FileIdentity:
    """
    Write the gains and their settings atomically, keeping the store's mode.

    :param path: the store
    :param gain_y: k_y
    :param gain_r: k_r
    :param settings: what the gains were learned with
    :return: the identity of the file written (see :func:`file_identity`)
    :raises OSError: if the directory cannot be written
    """
    return _write(Path(path), {'format': FORMAT, 'version': VERSION, 'gain_y': gain_y,
                               'gain_r': gain_r, 'settings': asdict(settings)})


def save_estimate(path: Path, parameters: Sequence[float], covariance: np.ndarray,
                  settings: EstimateSettings) -> FileIdentity:
    """
    Write a self-tuner's estimate, its covariance and their settings atomically.

    :param path: the store
    :param parameters: ``[r0, ..., s0, ...]``
    :param covariance: ``P``, ``len(parameters)`` square
    :param settings: what the estimate belongs to
    :return: the identity of the file written (see :func:`file_identity`)
    :raises OSError: if the directory cannot be written
    :raises ValueError: if a value is not finite
    """
    return _write(Path(path), {
        'format': FORMAT, 'version': VERSION, 'law': DIRECT_STR,
        'parameters': [float(v) for v in parameters],
        'covariance': [[float(v) for v in row] for row in np.asarray(covariance)],
        'settings': settings.document()})


def save_store(path: Path, values: tuple, settings: StoreSettings) -> FileIdentity:
    """
    Write what either law learned: ``(k_y, k_r)`` or ``(parameters, covariance)``.

    :param path: the store
    :param values: the gains, or the estimate and its covariance
    :param settings: :class:`GainSettings` or :class:`EstimateSettings`
    :return: the identity of the file written
    :raises OSError: if the directory cannot be written
    :raises ValueError: if a value is not finite
    """
    if isinstance(settings, EstimateSettings):
        return save_estimate(path, values[0], values[1], settings)
    return save_gains(path, values[0], values[1], settings)


def _write(path: Path, document: dict[str, Any]) -> FileIdentity:
    """Write ``document`` as the store, atomically, keeping the store's mode."""
    text = json.dumps(document, indent=2, allow_nan=False) + '\n'
    try:
        mode: Optional[int] = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = None
    handle, temporary = _create_temporary(path)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as file:
            if mode is not None:
                os.fchmod(file.fileno(), mode)
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
            status = os.fstat(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    return _identity(status)


def _create_temporary(path: Path) -> tuple[int, str]:
    """Create ``.<name>.XXXXXXXX`` beside ``path``, mode 0666 less the umask; return it open."""
    while True:
        suffix = ''.join(secrets.choice(_SUFFIX_CHARACTERS) for _ in range(_SUFFIX_LENGTH))
        temporary = str(path.parent / f'.{path.name}.{suffix}')
        try:
            return os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC,
                           0o666), temporary
        except FileExistsError:
            continue


def _identity(status: os.stat_result) -> FileIdentity:
    return status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns


def file_identity(path: Path) -> Optional[FileIdentity]:
    """
    Return what identifies the file at ``path`` now (symlinks followed), None if there is none.

    Every save makes a new file, so the identity changes with every write by anyone.

    :param path: the store
    :return: ``(device, inode, size, mtime_ns)``, or None
    :raises OSError: if the path cannot be examined
    """
    try:
        return _identity(os.stat(path))
    except FileNotFoundError:
        return None


def _kind(mode: int) -> str:
    return next((name for test, name in _FILE_TYPES if test(mode)), 'not a regular file')


def read_store(path: Path) -> Optional[tuple[bytes, FileIdentity]]:
    """
    Read a store's bytes, if it is a regular file of at most :data:`MAX_STORE_BYTES`.

    The path is examined before it is opened (a device is never opened), opened without
    blocking (a FIFO would block until a writer came) and examined again on the open file,
    and at most one byte more than the limit is read.

    :param path: the store
    :return: ``(content, identity)``, or None if there is no file
    :raises StoreFileError: if it is not a regular file, too large or unreadable
    """
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise StoreFileError(path, f'not a regular file ({_kind(mode)})')
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    except OSError as error:
        raise StoreFileError(path, f'cannot read: {error.strerror}') from None
    try:
        status = os.fstat(handle)
        if not stat.S_ISREG(status.st_mode):  # replaced between the two looks
            raise StoreFileError(path, f'not a regular file ({_kind(status.st_mode)})')
        if status.st_size > MAX_STORE_BYTES:
            raise StoreFileError(path, f'{status.st_size} bytes, larger than a gain store can '
                                 f'be ({MAX_STORE_BYTES} bytes)')
        chunks, size = [], 0
        while size <= MAX_STORE_BYTES:
            chunk = os.read(handle, MAX_STORE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_STORE_BYTES:  # it grew while read
            raise StoreFileError(path, f'more than {MAX_STORE_BYTES} bytes, larger than a gain '
                                 'store can be')
    except OSError as error:
        raise StoreFileError(path, f'cannot read: {error.strerror}') from None
    finally:
        os.close(handle)
    return b''.join(chunks), _identity(status)


def remove_stale_temporaries(path: Path,
                             older_than: float = STALE_TEMPORARY_SECONDS) -> list[Path]:
    """
    Remove the temporary files interrupted saves of this store left beside it.

    Only regular files named ``.<name>.XXXXXXXX`` (the pattern of :func:`save_gains`), owned
    by this user and not modified for ``older_than`` seconds are removed (a younger one may
    be a save in progress); anything that cannot be examined or removed is left alone.

    :param path: the store
    :param older_than: seconds since the last modification
    :return: the files removed
    """
    path = Path(path)
    pattern = re.compile(re.escape(f'.{path.name}.') + f'[{_SUFFIX_CHARACTERS}]'
                         f'{{{_SUFFIX_LENGTH}}}')
    removed = []
    try:
        names = os.listdir(path.parent)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        if not pattern.fullmatch(name):
            continue
        candidate = path.parent / name
        try:
            status = os.lstat(candidate)
            if stat.S_ISREG(status.st_mode) and status.st_uid == os.geteuid() and \
                    now - status.st_mtime > older_than:
                candidate.unlink()
                removed.append(candidate)
        except OSError:
            continue
    return removed


def load_gains(path: Path, settings: StoreSettings) -> tuple:
    """
    Read gains (or a self-tuner's estimate) learned with ``settings``.

    :param path: the store
    :param settings: the settings in force now
    :return: ``(k_y, k_r)``, or ``(parameters, covariance)`` (see :func:`parse_store`)
    :raises StoreFileError: if the path is not a regular file of bounded size, or unreadable
    :raises GainStoreError: if the file is missing, malformed or for other settings
    """
    found = read_store(path)
    if found is None:
        raise GainStoreError(f'{path}: no stored gains yet')
    return parse_store(path, found[0], settings)


def parse_gains(path: Path, content: bytes, settings: GainSettings) -> tuple[float, float]:
    """
    Return the gains a store's content holds for ``settings``.

    :param path: the store (for the messages)
    :param content: what :func:`read_store` read
    :param settings: the settings in force now
    :return: ``(k_y, k_r)``
    :raises GainStoreError: if the content is not a gain store, or one of other settings
    """
    document = _document(path, content, MRAC)
    gains = document.get('gain_y'), document.get('gain_r')
    if not all(_is_finite_number(g) for g in gains):
        raise GainStoreError(f'{path}: the gains are missing or not finite: {gains}')
    stored = document.get('settings')
    if stored != asdict(settings):
        raise GainStoreError(
            f'{path}: the gains were learned with other settings ({stored}); now '
            f'{asdict(settings)}')
    return float(gains[0]), float(gains[1])


def parse_estimate(path: Path, content: bytes,
                   settings: EstimateSettings) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the estimate and covariance a store's content holds for ``settings``.

    :param path: the store (for the messages)
    :param content: what :func:`read_store` read
    :param settings: the settings in force now
    :return: ``(parameters, covariance)``
    :raises GainStoreError: if the content is not a self-tuner's store, is of other settings,
        or its estimate is not finite or not of the shape ``2*str_order`` (a covariance
        square, symmetric and positive definite)
    """
    document = _document(path, content, DIRECT_STR)
    stored = document.get('settings')
    if stored != settings.document():
        raise GainStoreError(
            f'{path}: the estimate was learned with other settings ({stored}); now '
            f'{settings.document()}')
    m = 2 * settings.str_order
    parameters, covariance = document.get('parameters'), document.get('covariance')
    if not (isinstance(parameters, list) and len(parameters) == m and
            all(map(_is_finite_number, parameters))):
        raise GainStoreError(f'{path}: the estimate must be {m} finite numbers (2*str_order); '
                             f'it is {parameters}')
    if not (isinstance(covariance, list) and len(covariance) == m and all(
            isinstance(row, list) and len(row) == m and all(map(_is_finite_number, row))
            for row in covariance)):
        raise GainStoreError(f'{path}: the covariance must be {m} x {m} finite numbers '
                             '(2*str_order square)')
    p = np.array(covariance, dtype=float)
    if not np.array_equal(p, p.T):
        raise GainStoreError(f'{path}: the covariance is not symmetric')
    smallest = float(np.linalg.eigvalsh(p)[0])
    if not smallest > 0.0:
        raise GainStoreError(f'{path}: the covariance is not positive definite (smallest '
                             f'eigenvalue {smallest:.6g})')
    return np.array(parameters, dtype=float), p


def parse_store(path: Path, content: bytes, settings: StoreSettings) -> tuple:
    """
    Return what a store holds for either law: see :func:`parse_gains`, :func:`parse_estimate`.

    :param path: the store (for the messages)
    :param content: what :func:`read_store` read
    :param settings: :class:`GainSettings` or :class:`EstimateSettings`
    :return: ``(k_y, k_r)`` or ``(parameters, covariance)``
    :raises GainStoreError: if it holds nothing usable for these settings
    """
    if isinstance(settings, EstimateSettings):
        return parse_estimate(path, content, settings)
    return parse_gains(path, content, settings)


def _is_finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


def _document(path: Path, content: bytes, law: str) -> dict[str, Any]:
    """Return the store's JSON document if it is a gain store of ``law``; else refuse."""
    try:
        document = json.loads(content.decode('utf-8'))
    except UnicodeDecodeError as error:
        raise GainStoreError(f'{path}: not a gain store (not UTF-8: {error})') from None
    except json.JSONDecodeError as error:
        raise GainStoreError(f'{path}: not a gain store (truncated or corrupt: {error})') \
            from None
    if not isinstance(document, dict) or document.get('format') != FORMAT or \
            document.get('version') != VERSION:
        raise GainStoreError(f'{path}: not a gain store of this version')
    stored = document.get('law', MRAC)
    if stored != law:
        raise GainStoreError(f'{path}: the store holds what law {stored!r} learned; this '
                             f'controller runs law {law!r}')
    return document
