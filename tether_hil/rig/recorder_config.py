"""Parameters and paths of the recorder node ``tether_recorder``, validated (pure: no ROS
client library). The table is ``RECORDER_PARAMS``.
"""
from __future__ import annotations

import ctypes
import errno
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from tether_rig.errors import ConfigError
from tether_rig.params import ParamSpec

_AT_FDCWD = -100  # fcntl.h
_RENAME_EXCHANGE = 2  # linux/fs.h
RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bag_path', 'str', '',
              'directory of the bag to write (required); it must not exist or be empty '
              'unless overwrite is true'),
    ParamSpec('overwrite', 'bool', False,
              'replace an existing bag at bag_path (only a directory holding a bag\'s files)'),
    ParamSpec('discard_partial', 'bool', False,
              'with overwrite: delete the partial bag a killed recorder left in '
              '.NAME.partial/ beside bag_path (refused otherwise)'),
)


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's own settings, validated."""

    bag_path: str
    overwrite: bool = False
    discard_partial: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.bag_path, str) or not self.bag_path.strip():
            raise ConfigError(f'bag_path = {self.bag_path!r}: required, the directory of the '
                              'bag to write (-p bag_path:=DIR)')
        for name in ('overwrite', 'discard_partial'):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be true or false')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'RecorderConfig':
        return cls(bag_path=values['bag_path'], overwrite=values['overwrite'],
                   discard_partial=values['discard_partial'])


def staging_dir(bag_path: Path) -> Path:
    """Where a recorder that replaces the bag at ``bag_path`` writes the new one until it is
    finalised: ``PARENT/.NAME.partial/NAME`` (same file system, so the swap is a rename)."""
    return bag_path.parent / f'.{bag_path.name}.partial' / bag_path.name


def writes_into(bag_path: Path, overwrite: bool) -> Path:
    """Where the recorder writes the bag: ``bag_path``, or its :func:`staging_dir` when it
    replaces the bag there (``overwrite`` and a folder that is not empty)."""
    replaces = overwrite and bag_path.is_dir() and any(bag_path.iterdir())
    return staging_dir(bag_path) if replaces else bag_path


def check_partial(bag_path: Path, discard: bool, flag: str) -> None:
    """ConfigError if the staging folder of ``bag_path`` holds anything (the partial bag of
    a recorder killed while replacing it, which ``bag recover`` can still save) and
    ``discard`` is false; ``flag`` is how the user says discard."""
    folder = staging_dir(bag_path).parent
    if discard or not folder.is_dir() or not any(folder.iterdir()):
        return
    raise ConfigError(f'{folder} holds a partial bag left by a recorder killed while replacing '
                      f'{bag_path} (tether-hil bag recover {staging_dir(bag_path)} saves it); '
                      f'{flag} deletes it')


def swap_in(new: Path, target: Path) -> None:
    """Put the directory ``new`` at ``target`` in one step: renameat2(RENAME_EXCHANGE), so
    that ``target`` holds the old bag or the new one at every moment (a SIGKILL cannot
    leave it missing); the old one is then at ``new``. Where the kernel or the file system
    cannot exchange (or ``target`` is gone): two renames, the old one to ``new.old``."""
    if target.exists():
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = getattr(libc, 'renameat2', None)
        if renameat2 is not None:
            renameat2.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                  ctypes.c_uint)
            if renameat2(_AT_FDCWD, os.fsencode(new), _AT_FDCWD, os.fsencode(target),
                         _RENAME_EXCHANGE) == 0:
                return
            code = ctypes.get_errno()
            if code not in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
                raise OSError(code, f'cannot swap {new} and {target}: {os.strerror(code)}')
        os.rename(target, new.with_name(new.name + '.old'))
    os.rename(new, target)


__all__ = ['RecorderConfig', 'staging_dir', 'writes_into', 'check_partial', 'swap_in']
