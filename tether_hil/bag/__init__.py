"""rosbag2-compatible MCAP bags of the rig: format, writer, reader and crash recovery.

Pure Python (no ROS client library): the caller hands in CDR bytes, type names and ros2msg
definitions. The package follows the mcap package's split (:mod:`~tether_hil.bag.format`:
records and constants, :mod:`~tether_hil.bag.writer`, :mod:`~tether_hil.bag.reader`,
:mod:`~tether_hil.bag.recover`); this module is its API, as ros2bag's ``api``.

A bag is a directory ``DIR`` holding ``metadata.yaml`` and ``DIR_0.mcap``, laid out as
rosbag2 Jazzy writes them: metadata version 9, storage ``mcap``, MCAP profile ``ros2``,
schemas ``ros2msg``, messages ``cdr``, channel metadata ``offered_qos_profiles`` (a YAML
string) and ``topic_type_hash``, an MCAP metadata record ``rosbag2`` holding the YAML of the
bag's metadata, statistics, chunk, message and metadata indexes. Besides ``rosbag2`` the
MCAP carries these metadata records (string to string maps):

========================= ====================================================================
record                    content
========================= ====================================================================
``tether_hil.version``    ``package``, ``version``: who wrote the bag (written by the writer)
``tether_hil.parameters`` node name -> JSON object of that node's parameters
``tether_hil.law``        law summary key -> JSON value (:meth:`TensionLaw.summary`)
``tether_hil.profile``    the stored tension profile the commands follow (``optimal``)
``tether_hil.platform``   the machine the bag was made on (:mod:`~tether_hil.bag.platform`)
``tether_hil.recovered``  written by :func:`recover`: what it kept and dropped
========================= ====================================================================

Integrity: each of these records is also written, as JSON in a ``std_msgs/String``, on the
channel ``/tether_hil/run_record``, that is inside the compressed chunks whose CRCs the
reader checks; the writer also writes the data section's CRC, and the reader checks it and
the summary's, and counts the messages of each channel against the Statistics record (and
``metadata.yaml``'s per-topic counts against it). An in-place edit of any byte therefore
fails to read as "edited or corrupt", and a record that differs from its bound copy names
the record. Without a key this stops
edits, not a forger who rewrites the whole file.

Crash safety: chunks are small and the writer closes the open chunk and flushes the file
every ``flush_interval_s`` (wall clock), so a SIGKILL loses at most that much data plus the
chunk being written. ``metadata.yaml`` is written at open (zero counts) and again at close;
a killed bag is made readable again by :func:`recover`. There is no fsync: data handed to
the kernel survives a killed process, not a power cut.

Versions: a bag is readable when its ``tether_hil.version`` has the reader's major version
(and, while the major version is 0, the reader's minor version).
"""
from tether_hil.bag.format import (  # noqa: F401 (the package's public names)
    DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, INFINITE_NS, INT64_MAX, LAW_RECORD, LIBRARY,
    MCAP_MAGIC, MESSAGE_ENCODING, METADATA_FILE, METADATA_VERSION, NS_PER_S, ORIGINAL_SUFFIX,
    PACKAGE, PARAMETERS_RECORD, PLATFORM_RECORD, PROFILE, PROFILE_RECORD, QOS_KEYS,
    RECOVERED_RECORD, ROS_DISTRO, ROSBAG2_RECORD, RUN_RECORD_DEFINITION, RUN_RECORD_TOPIC,
    RUN_RECORD_TYPE, SCHEMA_ENCODING, STORAGE_IDENTIFIER, VERSION, VERSION_RECORD,
    WRITER_RECORDS, QosProfile, TopicSpec, law_metadata, parameters_metadata, parse_qos_yaml,
    qos_yaml, quote, shorten)
from tether_hil.bag.reader import Bag, BagMessage, BagTopic, info, read_bag  # noqa: F401
from tether_hil.bag.recover import RecoverReport, recover  # noqa: F401
from tether_hil.bag.writer import BagWriter, check_target  # noqa: F401
