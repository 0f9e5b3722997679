"""Fixtures of the replay tests: bags copied through the writer with edits."""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

import pytest

from tether_hil import bag


def rewrite_bag(src: Path, dst: Path, edit_message: Optional[Callable] = None,
                edit_metadata: Optional[Callable] = None) -> Path:
    """``src`` written again through BagWriter, messages (``edit_message(i, m)``: the new
    message or None to drop it) and metadata records (``edit_metadata(records)``) edited on
    the way: a whole-file rewrite, whose bound copies are written anew."""
    original = bag.read_bag(src)
    topics = [bag.TopicSpec(t.name, t.type_name, t.definition, t.qos_yaml, t.type_hash)
              for t in original.topics.values()]
    metadata = {k: v for k, v in original.metadata.items() if k not in bag.WRITER_RECORDS}
    if edit_metadata is not None:
        metadata = edit_metadata(metadata)
    with bag.BagWriter(dst, topics, metadata=metadata) as writer:
        for i, m in enumerate(original.messages):
            m = m if edit_message is None else edit_message(i, m)
            if m is not None:
                writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return dst


@pytest.fixture
def rewrite() -> Callable[..., Path]:
    return rewrite_bag
