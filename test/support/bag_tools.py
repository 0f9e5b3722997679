"""Helpers of the bag tests (test/replay): a short real bag, the CLI as a function, and
what a forger does to a file."""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

from tether_hil.cli import main

ROOT = Path(__file__).resolve().parents[2]


def make_short_bag(directory: Path) -> Path:
    """0.3 orbits of the default case as ``simulate --bag`` writes them (326 steps)."""
    code = main(['simulate', '--params-file', str(ROOT / 'config' / 'default.yaml'),
                 '--orbits', '0.3', '--bag', str(directory)])
    assert code == 0
    return directory


def run_tool(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(directory: Path) -> dict[str, bytes | None]:
    """Every file under ``directory`` (None for a folder)."""
    if not directory.exists():
        return {}
    return {str(p.relative_to(directory)): None if p.is_dir() else p.read_bytes()
            for p in sorted(directory.rglob('*'))}


def mcap_of(directory: Path) -> Path:
    return next(directory.glob('*.mcap'))


def fix_data_crc(path: Path) -> None:
    """Recompute the data-section CRC after an edit, as a forger would."""
    data = bytearray(path.read_bytes())
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]
    data_end = summary_start - 13
    struct.pack_into('<I', data, data_end + 9, zlib.crc32(bytes(data[:data_end])))
    path.write_bytes(bytes(data))


def assert_one_line(code: int, out: str, err: str, status: int, *needles: str) -> str:
    """Exit ``status``, nothing on stdout, one error line holding every needle."""
    assert code == status, err
    assert out == '', out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith('tether-hil: error: '), err
    assert len(lines[0]) < 1000
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]
