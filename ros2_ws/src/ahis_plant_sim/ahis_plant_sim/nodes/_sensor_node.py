"""The sensor nodes' one shape: AdcFrame in → one calibrated reading out, per frame."""
from __future__ import annotations

from rclpy.node import Node

from ahis_common.ros import publisher, subscription
from ahis_common.topics import topic
from ahis_plant_sim.core.sensors import SENSORS_SCHEMA, SENSORS_SECTION, SensorConfig, sensor_config
from ahis_plant_sim.nodes._params import load_node_config


class SensorNode(Node):
    """A node that answers every AdcFrame on ``adc`` with one reading on ``OUTPUT``.

    A subclass names itself (``NODE_NAME``), its output topic key (``OUTPUT``, from
    :mod:`ahis_common.topics`) and fills the reading in :meth:`convert`. The reading message
    is allocated once: the 1 kHz path only sets its fields.
    """

    NODE_NAME = ""
    OUTPUT = ""

    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node keywords (a container passes ``cli_args``, ``use_global_arguments``)."""
        super().__init__(self.NODE_NAME, **node_options)
        # the sensor chain's calibration, shared with the plant's emulation of it: declared read-only
        self.config = sensor_config(load_node_config(self, "sensors.yaml", SENSORS_SECTION, SENSORS_SCHEMA),
                                    "ROS parameters")
        self._out = topic(self.OUTPUT).msg_class()
        self._pub = publisher(self, self.OUTPUT)
        self._sub = subscription(self, "adc", self._on_frame)

    def _on_frame(self, frame) -> None:
        out = self._out
        out.header = frame.header
        out.sequence = frame.sequence
        self.convert(self.config, frame, out)
        self._pub.publish(out)

    def convert(self, config: SensorConfig, frame, out) -> None:
        """Set ``out``'s calibrated fields and ``valid`` from ``frame`` (header and sequence are set)."""
        raise NotImplementedError
