"""Parameters of the recorder node ``tether_recorder``, validated (pure: no ROS client
library). The table is ``tether_rig.params.RECORDER_PARAMS``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from tether_rig.errors import ConfigError


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's own settings, validated."""

    bag_path: str
    overwrite: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.bag_path, str) or not self.bag_path.strip():
            raise ConfigError(f'bag_path = {self.bag_path!r}: required, the directory of the '
                              'bag to write (-p bag_path:=DIR)')
        if not isinstance(self.overwrite, bool):
            raise ConfigError(f'overwrite = {self.overwrite!r}: must be true or false')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'RecorderConfig':
        return cls(bag_path=values['bag_path'], overwrite=values['overwrite'])


__all__ = ['RecorderConfig']
