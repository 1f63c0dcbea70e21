"""
Learned gains on disk, so that a restarted controller resumes where it was.

The file is JSON: the gains and the settings they were learned with (``sign_b``,
``gamma_y``, ``gamma_r`` and the user's ``gain_store_key``, which should name what the
controller cannot know, such as the reference model's ``a_m`` and ``b_m``). It is written
atomically (a temporary file in the same directory, fsync, rename), so a crash leaves either
the old file or the new one, never half of one. Reading refuses, with the reason, a file that
is missing, not JSON, incomplete, non-finite or written with other settings. No rclpy here.
"""

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
import tempfile

FORMAT = 'direct_str_ros controller gains'
VERSION = 1


class GainStoreError(ValueError):
    """A gain store cannot be used; the message says why."""


@dataclass(frozen=True)
class GainSettings:
    """The settings learned gains belong to."""

    sign_b: int
    gamma_y: float
    gamma_r: float
    key: str


def save_gains(path: Path, gain_y: float, gain_r: float, settings: GainSettings) -> None:
    """
    Write the gains and their settings atomically.

    :param path: the store
    :param gain_y: k_y
    :param gain_r: k_r
    :param settings: what the gains were learned with
    :raises OSError: if the directory cannot be written
    """
    path = Path(path)
    document = {'format': FORMAT, 'version': VERSION, 'gain_y': gain_y, 'gain_r': gain_r,
                'settings': asdict(settings)}
    text = json.dumps(document, indent=2, allow_nan=False) + '\n'
    handle, temporary = tempfile.mkstemp(prefix=f'.{path.name}.', dir=path.parent)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)


def load_gains(path: Path, settings: GainSettings) -> tuple[float, float]:
    """
    Read gains learned with ``settings``.

    :param path: the store
    :param settings: the settings in force now
    :return: ``(k_y, k_r)``
    :raises GainStoreError: if the file is missing, unreadable, malformed or for other settings
    """
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        raise GainStoreError(f'{path}: no stored gains yet') from None
    except (OSError, UnicodeDecodeError) as error:
        raise GainStoreError(f'{path}: cannot read: {error}') from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise GainStoreError(f'{path}: not a gain store (truncated or corrupt: {error})') \
            from None
    if not isinstance(document, dict) or document.get('format') != FORMAT or \
            document.get('version') != VERSION:
        raise GainStoreError(f'{path}: not a gain store of this version')
    gains = document.get('gain_y'), document.get('gain_r')
    if not all(isinstance(g, (int, float)) and not isinstance(g, bool) and math.isfinite(g)
               for g in gains):
        raise GainStoreError(f'{path}: the gains are missing or not finite: {gains}')
    stored = document.get('settings')
    if stored != asdict(settings):
        raise GainStoreError(
            f'{path}: the gains were learned with other settings ({stored}); now '
            f'{asdict(settings)}')
    return float(gains[0]), float(gains[1])
