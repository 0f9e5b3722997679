"""The recorder's command streams: the primary's order is kept, a witness copy is written
once and only when the primary never delivers it (tether_hil.rig.merged_subscriptions)."""
from __future__ import annotations

from tether_hil.rig.merged_subscriptions import Witnessed


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def message(k: int, publisher: str = 'controller') -> tuple[bytes, dict]:
    return (f'{publisher} {k}'.encode(),
            {'source_timestamp': 1_000 * k, 'publication_sequence_number': k})


def streams():
    written, clock = [], Clock()
    return Witnessed(lambda data, info: written.append(data), 2.0, 10**12, clock), written, clock


def test_the_primary_keeps_its_order_whatever_the_witnesses_heard_first():
    w, written, clock = streams()
    for k in range(40, 50):  # live copies reach the witnesses before the primary's history
        w.witness(*message(k))
    for k in range(50):
        w.primary(*message(k))
        clock.now += 0.01
    clock.now += 10.0
    w.release()
    assert written == [message(k)[0] for k in range(50)]


def test_a_message_only_a_witness_hears_is_written_after_its_hold():
    w, written, clock = streams()
    w.witness(*message(7, 'rogue'))
    w.witness(*message(7, 'rogue'))  # heard by both witnesses
    w.release()
    assert written == []  # held
    clock.now = 2.5
    w.release()
    assert written == [b'rogue 7']
    w.primary(*message(7, 'rogue'))  # a late primary copy is not written again
    assert written == [b'rogue 7']


def test_release_everything_writes_what_is_still_held():
    w, written, _ = streams()
    w.witness(*message(3, 'rogue'))
    w.release(everything=True)
    assert written == [b'rogue 3']
