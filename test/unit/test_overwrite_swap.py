"""Replacing a bag (``--overwrite``): the swap is one rename, and a partial bag in the staging
folder is deleted only when asked (issue 24)."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tether_hil.rig import recorder_config
from tether_hil.rig.recorder_config import check_partial, staging_dir, swap_in
from tether_rig.errors import ConfigError

REFERENCE_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'linear'


def make_bag(folder, text: str):
    folder.mkdir(parents=True)
    (folder / 'metadata.yaml').write_text(text)
    return folder


def test_the_swap_is_a_single_exchange_never_two_renames(tmp_path, monkeypatch):
    """A SIGKILL between two renames left both bags in the staging folder and none at the
    bag path; the exchange leaves the path holding one bag or the other at every moment."""
    target = make_bag(tmp_path / 'bag', 'old')
    new = make_bag(staging_dir(target), 'new')
    renames = []
    monkeypatch.setattr(os, 'rename', lambda *a: renames.append(a))
    swap_in(new, target)
    assert renames == []  # renameat2(RENAME_EXCHANGE) alone
    assert (target / 'metadata.yaml').read_text() == 'new'
    assert (new / 'metadata.yaml').read_text() == 'old'  # removed with the staging folder


def test_without_an_exchange_the_swap_falls_back_to_two_renames(tmp_path, monkeypatch):
    target = make_bag(tmp_path / 'bag', 'old')
    new = make_bag(staging_dir(target), 'new')

    class NoExchange:  # a libc without renameat2
        def __init__(self, *args, **kwargs) -> None:
            pass
    monkeypatch.setattr(recorder_config.ctypes, 'CDLL', NoExchange)
    swap_in(new, target)
    assert (target / 'metadata.yaml').read_text() == 'new'
    assert (new.with_name('bag.old') / 'metadata.yaml').read_text() == 'old'


def test_a_swap_onto_a_removed_bag_is_a_rename(tmp_path):
    target = tmp_path / 'bag'
    new = make_bag(staging_dir(target), 'new')
    swap_in(new, target)
    assert (target / 'metadata.yaml').read_text() == 'new'


def test_a_partial_bag_is_deleted_only_when_asked(tmp_path):
    target = make_bag(tmp_path / 'bag', 'old')
    check_partial(target, False, '--discard-partial')  # no staging folder
    staging_dir(target).parent.mkdir()
    check_partial(target, False, '--discard-partial')  # an empty one
    make_bag(staging_dir(target), 'partial')
    with pytest.raises(ConfigError) as err:
        check_partial(target, False, '--discard-partial')
    message = str(err.value)
    assert str(staging_dir(target).parent) in message and '--discard-partial' in message
    assert f'tether-hil bag recover {staging_dir(target)}' in message
    check_partial(target, True, '--discard-partial')


def test_run_overwrite_refuses_to_delete_a_partial_bag_naming_it(capsys, tmp_path):
    """It deleted ``.NAME.partial/`` silently, a partial (even recovered) bag inside."""
    from tether_hil import cli

    target = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAG, target)
    shutil.copytree(REFERENCE_BAG, staging_dir(target))  # what a killed recorder left
    code = cli.main(['run', '--overwrite', '--bag', str(target), '--no-plot'])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f'tether-hil: error: {staging_dir(target).parent} holds a partial bag')
    assert '--discard-partial deletes it' in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in staging_dir(target).iterdir()) == sorted(
        p.name for p in REFERENCE_BAG.iterdir())
