"""rosbag2-compatible MCAP bags: one reader, one writer, one message-definition parser (no rclpy).

Reading (:class:`BagReader`): one pass over a bag keeps where the wanted
topics' messages are; then numeric fields come out as arrays straight from
the CDR bytes (:meth:`BagReader.series`, the path for the 1 kHz streams),
messages in log-time order as bytes or decoded (:meth:`BagReader.messages`),
and the step markers as :class:`StepMarker` (:meth:`BagReader.step_markers`).
A bag cut short by a killed recorder is read up to its last complete chunk.

Writing (:class:`BagWriter`): a bag directory in rosbag2's layout (MCAP file
with ``ros2msg`` schemas and CDR messages, metadata.yaml), chunks written whole
so a killed writer loses at most the open chunk; :func:`repair` makes such a
bag whole again.

Message definitions (:func:`message_definition`, :class:`MessageLayout`): the
schema text rosbag2 embeds for an installed type, and the CDR layout of a
message read back from that text.

Every failure is a :class:`BagError` whose text names the file and says what to do.
Implementation modules are private (``_reader``, ``_rosbag2``, ``_mcap``,
``_msgdef``); use the names below.
"""
from ahis_sysid.bag._errors import BagError, BagExistsError
from ahis_sysid.bag._mcap import ChannelInfo
from ahis_sysid.bag._msgdef import (DELIMITER, PRIMITIVES, MessageLayout, interface_file, message_definition,
                                    parse_ros2msg, type_description_hash)
from ahis_sysid.bag._reader import STEP_MARKER_TOPIC, BagReader, StepMarker, TopicSeries, read_step_markers
from ahis_sysid.bag._rosbag2 import (BagInfo, BagTopic, BagWriter, RepairReport, bag_info, qos_profiles,
                                     read_metadata, repair)

__all__ = [
    "BagError", "BagExistsError",
    "BagReader", "ChannelInfo", "TopicSeries", "StepMarker", "STEP_MARKER_TOPIC", "read_step_markers",
    "BagWriter", "BagTopic", "read_metadata", "bag_info", "BagInfo", "repair", "RepairReport", "qos_profiles",
    "message_definition", "type_description_hash", "interface_file", "parse_ros2msg", "MessageLayout",
    "PRIMITIVES", "DELIMITER",
]
