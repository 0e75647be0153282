"""Reading and writing ROS 2 bags: MCAP by the ``ros2`` profile, in a rosbag2 bag directory.

The one package for bag files, shared by the recorder, the player and the
``tether-sim bag`` commands.  The files are the ones rosbag2's MCAP storage
plugin (``rosbag2_storage_mcap``) writes, so ``ros2 bag info``/``ros2 bag
play``, Foxglove, the ``mcap``/``mcap-ros2-support`` packages and the
``rosbags`` package read them as their own:

* MCAP header profile ``ros2``; one schema per message type, named
  ``pkg/msg/Type``, encoding ``ros2msg``, data the full ``.msg`` text with its
  dependencies appended the way rosbag2 does (:mod:`.msgdefs`);
* one channel per topic, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (the publishers' QoS as rosbag2 serializes it, a
  YAML sequence in text, metadata version 9 spelling: :mod:`.qos`,
  :mod:`.yaml_emit`) and ``topic_type_hash`` (RIHS01);
* chunked, zstd-compressed chunks with CRCs, message indexes, chunk indexes,
  repeated schemas/channels, statistics and summary offsets; a ``rosbag2``
  metadata record with ``serialized_metadata``, as rosbag2 writes at close
  (:mod:`.writer`);
* a bag directory ``<name>/`` with ``<name>_0.mcap`` and ``metadata.yaml``
  (``rosbag2_bagfile_information``, version 9: :mod:`.metadata`).

Messages are stored as the serialized CDR bytes received (never decoded and
re-encoded; :mod:`.cdr` reads the stamps of fixed layouts).  Every problem
with a file is a :class:`~tether_sim.errors.BagError` with a one-line
message.  Readers and writers do no I/O in their constructors: ``open()``
(or ``with``) does it, ``close()`` finishes, as in ``rosbags.rosbag2``.
Nothing here imports rclpy at import time.  The analysis of a recorded run
(the libration series) is :mod:`tether_sim.bag.report`.
"""

from __future__ import annotations

from tether_sim.bag.cdr import clock_ns, has_leading_stamp, stamp_ns
from tether_sim.bag.metadata import METADATA_VERSION, TopicInfo
from tether_sim.bag.msgdefs import get_message_class, message_definition, type_hash
from tether_sim.bag.qos import MAX_DEPTH, check_qos_profile, dump_qos_yaml, parse_qos_yaml, qos_from_dict, qos_to_dict
from tether_sim.bag.reader import BagMessage, BagReader
from tether_sim.bag.writer import BagWriter
from tether_sim.bag.yaml_emit import dump_yaml
from tether_sim.errors import BagError

__all__ = [
    "BagError", "BagWriter", "BagReader", "BagMessage", "TopicInfo", "message_definition", "qos_to_dict",
    "qos_from_dict", "check_qos_profile", "dump_qos_yaml", "parse_qos_yaml", "dump_yaml", "get_message_class",
    "stamp_ns", "clock_ns", "has_leading_stamp", "type_hash", "METADATA_VERSION", "MAX_DEPTH",
]
