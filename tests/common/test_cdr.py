"""ahis_common.cdr.ScalarReader against rclpy's own serialisation (the reference), no graph.

Every frame_id length from 0 to 9 puts the fields after the header's string at each start
phase modulo 8; SweepProgress has five strings before its numbers. Values must come back
exactly (the same bytes decoded), so equality is asserted, not closeness.
"""
from __future__ import annotations

import math

import pytest
from rclpy.serialization import serialize_message

from ahis_common.cdr import ScalarReader, leaves
from ahis_common.topics import topic

LVDT_FIELDS = ("roll_angle_rad", "left_displacement_m", "right_displacement_m", "valid", "sequence",
               "header.stamp.sec", "header.stamp.nanosec")


@pytest.mark.parametrize("frame_id_length", range(10))
def test_every_asked_field_of_the_stream_types_reads_back_exactly(frame_id_length):
    frame_id = "x" * frame_id_length
    lvdt = topic("lvdt").msg_class(sequence=2**40 + 3, roll_angle_rad=-0.0125, left_displacement_m=1e-3,
                                   right_displacement_m=-2.5e-3, bounce_m=7.0, valid=True)
    pressure = topic("pressure").msg_class(sequence=9, left_pa=1.0, right_pa=2.0, differential_pa=-1.5e6, valid=False)
    command = topic("motor_command").msg_class(sequence=12345, motor_speed_rad_s=math.pi, excitation_rad_s=-1.0)
    for msg in (lvdt, pressure, command):
        msg.header.frame_id = frame_id
        msg.header.stamp.sec = -7
        msg.header.stamp.nanosec = 999_999_999
    assert ScalarReader(type(lvdt), LVDT_FIELDS).read(serialize_message(lvdt)) == \
        (-0.0125, 1e-3, -2.5e-3, True, 2**40 + 3, -7, 999_999_999)
    assert ScalarReader(type(pressure), ("valid", "differential_pa", "header.stamp.nanosec")).read(
        serialize_message(pressure)) == (False, -1.5e6, 999_999_999)
    assert ScalarReader(type(command), ("sequence", "motor_speed_rad_s")).read(serialize_message(command)) == \
        (12345, math.pi)


def test_fields_after_several_strings_of_every_length_read_back_exactly():
    cls = topic("sweep_progress").msg_class
    reader = ScalarReader(cls, ("eta_s", "step_index", "frequency_hz", "step_count"))
    for n in range(9):
        msg = cls(run_name="r" * n, kind="k" * (n % 3), state="s" * (8 - n), channel="", step_index=n,
                  step_count=40, frequency_hz=0.1 * n, eta_s=-1.0 - n)
        msg.header.frame_id = "f" * (n % 5)
        assert reader.read(serialize_message(msg)) == (-1.0 - n, n, 0.1 * n, 40)


def test_leaves_follow_the_generated_class_in_serialisation_order():
    kinds = leaves(topic("lvdt").msg_class)
    assert kinds[:3] == [("int32", "header.stamp.sec"), ("uint32", "header.stamp.nanosec"),
                         ("string", "header.frame_id")]
    assert ("bool", "valid") == kinds[-1] and ("uint64", "sequence") in kinds


def test_what_cannot_be_read_is_refused_when_the_reader_is_built():
    lvdt = topic("lvdt").msg_class
    with pytest.raises(ValueError, match="has no numeric scalar field roll_rate"):
        ScalarReader(lvdt, ("roll_angle_rad", "roll_rate"))
    with pytest.raises(ValueError, match="header.frame_id is a string"):
        ScalarReader(lvdt, ("header.frame_id",))
    status = topic("controller_status").msg_class   # an array before motor_speed_command_rad_s
    names = [name for _, name in leaves(status)]
    kinds = dict((name, kind) for kind, name in leaves(status))
    first_array = next(n for n in names if kinds[n] == "unsupported")
    assert names.index("motor_speed_command_rad_s") > names.index(first_array)
    with pytest.raises(ValueError, match=f"ControllerStatus.{first_array}: arrays and sequences cannot be passed"):
        ScalarReader(status, ("motor_speed_command_rad_s",))
