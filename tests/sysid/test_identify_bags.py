"""Bags → FRF tables and models: reader conformance, the twin sweep, truncation, bad input, CLI."""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ahis_plant_sim.core.lti import siso_response, transfer_function
from ahis_sysid.bag import BagError, BagReader, message_definition
from ahis_sysid.core.errors import StepDataError
from ahis_sysid.core.frf import read_frf_csv
from ahis_sysid.core.identify import identify_bag
from ahis_sysid.core.synthetic_bag import (StepSpec, TopicSpec, encode_series, simulate_stepped_sine, write_bag,
                                           write_run_bag)
from ahis_sysid.core.tf_fit import fit_transfer_function

REPO = Path(__file__).resolve().parents[2]
W_TO_Y = ([-97.64, 1.063e4], [1, 1.547, 176.7])   # RIG.md §8, kN·m → mrad
IN = "/rig/disturbance_command.roll_moment_nm"
OUT = "/sensors/lvdt.roll_angle_rad"


def _twin_run(freqs, periods=2, settle_s=10.0, noise=2e-5, seed=0):
    steps = [StepSpec(f, periods, settle_s, 800.0) for f in freqs]
    return simulate_stepped_sine(*W_TO_Y, steps, input_scale=1e-3, output_scale=1e3, noise_std=noise, seed=seed)


@pytest.fixture(scope="module")
def twin_bag(tmp_path_factory):
    """The §8 twin's w→y channel swept 0.1–10 Hz (ZOH-exact at 1 kHz, LVDT noise 20 µrad)."""
    # frequencies with a whole number of samples per period, as a sweep manager picks them
    freqs = 1.0 / (np.rint(1.0 / (np.geomspace(0.1, 10, 20) * 1e-3)) * 1e-3)
    run = _twin_run(freqs)
    return write_run_bag(tmp_path_factory.mktemp("bags") / "twin_sweep", run), run


class TestBagReader:
    def test_fields_match_the_mcap_ros2_decoder(self, tmp_path):
        """Conformance: messages encoded by mcap_ros2 itself (odd frame_id lengths, every field
        distinct) read back exactly through the direct CDR extraction."""
        from mcap_ros2.writer import Writer
        path = tmp_path / "conf.mcap"
        rng = np.random.default_rng(5)
        rows = []
        with open(path, "wb") as fh:
            w = Writer(fh)
            schema = w.register_msgdef("ahis_msgs/msg/MotorSpeedCommand", message_definition("ahis_msgs/msg/MotorSpeedCommand"))
            for k in range(300):
                frame = "x" * int(rng.integers(0, 9))
                row = dict(sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, 10**9)), sequence=int(rng.integers(0, 2**62)),
                           motor_speed_rad_s=float(rng.normal()), excitation_rad_s=float(rng.normal()))
                rows.append(row)
                w.write_message("/rig/motor_speed_command", schema, {
                    "header": {"stamp": {"sec": row["sec"], "nanosec": row["nanosec"]}, "frame_id": frame},
                    "sequence": row["sequence"], "motor_speed_rad_s": row["motor_speed_rad_s"],
                    "excitation_rad_s": row["excitation_rad_s"]}, log_time=k)
            w.finish()
        with BagReader(path) as got:
            s = got.series("/rig/motor_speed_command", ["header.stamp.sec", "header.stamp.nanosec", "sequence",
                                                        "motor_speed_rad_s", "excitation_rad_s"]).fields
        assert s["sequence"].tolist() == [r["sequence"] for r in rows]          # integers exact
        assert s["header.stamp.nanosec"].tolist() == [r["nanosec"] for r in rows]
        assert s["excitation_rad_s"].tolist() == [r["excitation_rad_s"] for r in rows]

    def test_synthetic_bag_opens_with_the_mcap_reader_and_rosbags(self, twin_bag):
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        bag, run = twin_bag
        mcap_file = next(bag.glob("*.mcap"))
        import itertools
        with open(mcap_file, "rb") as fh:
            decoded = make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/sensors/lvdt"])
            values = [m.roll_angle_rad for _s, _ch, _r, m in itertools.islice(decoded, 3000)]
        assert_allclose(values, run.response[:3000], rtol=0, atol=0)
        from rosbags.rosbag2 import Reader
        with Reader(bag) as r:
            assert r.message_count == BagReader(bag, []).message_count

    def test_missing_topic_and_field_are_errors_listing_what_exists(self, twin_bag):
        bag, _ = twin_bag
        with pytest.raises(BagError, match=r"no topic '/rig/nothing'.*topics: .*/sensors/lvdt"):
            BagReader(bag, []).series("/rig/nothing", ["x"])
        with pytest.raises(BagError, match=r"no numeric field 'roll_rad'.*fields: .*roll_angle_rad"):
            identify_bag(bag, IN, "/sensors/lvdt.roll_rad")


class TestTwinSweep:
    def test_identified_model_matches_the_twin_within_1_db_and_5_deg(self, twin_bag):
        bag, _ = twin_bag
        ident = identify_bag(bag, IN, OUT)
        assert (ident.input_unit, ident.output_unit) == ("kN·m", "mrad")   # research units by default
        assert len(ident.table) == 20 and ident.missing_steps == []
        fit = fit_transfer_function(ident.table, 2, 1)
        f = np.geomspace(0.1, 10, 200)
        true = siso_response(transfer_function(*W_TO_Y), f)
        est = siso_response(fit.model, f)
        assert np.max(np.abs(20 * np.log10(np.abs(est / true)))) < 1.0
        assert np.max(np.abs(np.degrees(np.angle(est / true)))) < 5.0

    def test_frf_points_equal_the_sampled_plant_response(self, twin_bag):
        """The emulator's plant is ZOH-exact, so each point is the discrete response e^{jωTs}
        of the ZOH equivalent. Noise (20 µrad on ≥ 2 mrad, ≥ 200 samples) gives < 0.1 %; the
        switching transient of the 2.1 Hz roll mode, decayed by exp(−0.77·10 s) ≈ 0.05 % of its
        resonant size (≈ 60 mrad/kN·m·0.8 kN·m), leaks ≲ 0.03 mrad/kN·m into the other bins:
        rtol 0.5 % plus atol 0.05 mrad/kN·m."""
        from scipy.signal import cont2discrete, tf2ss
        bag, _ = twin_bag
        table = identify_bag(bag, IN, OUT).table
        A, B, C, D = tf2ss(*W_TO_Y)
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), 1e-3, method="zoh")
        z = np.exp(2j * math.pi * table.freq_hz * 1e-3)
        H = np.array([(Cd @ np.linalg.solve(zk * np.eye(Ad.shape[0]) - Ad, Bd) + Dd).item() for zk in z])
        assert_allclose(table.response, H, rtol=5e-3, atol=0.05)

    def test_si_units_scale_the_frf_by_the_unit_factors(self, twin_bag):
        bag, _ = twin_bag
        research = identify_bag(bag, IN, OUT).table
        si = identify_bag(bag, IN, OUT, units="si")
        assert (si.input_unit, si.output_unit) == ("N·m", "rad")
        assert_allclose(si.table.response, research.response * 1e-3 / 1e3, rtol=1e-12)

    def test_motor_speed_channel_uses_the_excitation_reference_and_command_units(self, tmp_path):
        run = simulate_stepped_sine([-5.95], [1, 10.96, 0], [StepSpec(f, 2, 2.0, 5.0) for f in (0.5, 1, 2, 4)],
                                    input_scale=1 / -0.682, output_scale=1e3, channel="motor_speed")
        # lvdt field holds the displacement here; we name it as the output and keep SI for it
        bag = write_run_bag(tmp_path / "motor", run, channel="motor_speed")
        ident = identify_bag(bag, "/rig/motor_speed_command.motor_speed_rad_s", OUT)
        assert str(ident.reference) == "/rig/motor_speed_command.excitation_rad_s"
        assert ident.input_unit == "command_unit"


class TestBadBags:
    def test_truncated_bag_identifies_complete_steps_and_lists_the_missing(self, tmp_path):
        run = _twin_run([0.5, 1.0, 2.0, 3.0, 5.0, 8.0], settle_s=2.0)
        bag = write_run_bag(tmp_path / "cut", run, truncate_at=0.7)
        ident = identify_bag(bag, IN, OUT)
        assert ident.truncated
        assert ident.complete_steps and ident.missing_steps
        assert sorted(ident.complete_steps + ident.missing_steps) == list(range(6))
        assert max(ident.complete_steps) < min(ident.missing_steps)

    def test_step_with_a_gap_is_an_error_naming_step_and_topic(self, tmp_path):
        run = _twin_run([1.0, 2.0], settle_s=1.0)
        keep = np.ones(run.sequence.size, bool)
        i0 = int(np.searchsorted(run.sequence, run.steps[1].first_sequence))
        keep[i0 + 100:i0 + 110] = False   # 10 LVDT samples of step 1's window lost
        lvdt = encode_series("ahis_msgs/msg/LvdtReading", {"sequence": run.sequence[keep], "roll_angle_rad": run.response[keep]},
                             {"header.frame_id": ""})
        full = write_run_bag(tmp_path / "full", run)
        msgs, topics = [], []
        for ch, t, data in BagReader(full).messages():
            if ch.topic not in topics:
                topics.append(ch.topic)
            if ch.topic != "/sensors/lvdt":
                msgs.append((topics.index(ch.topic), t, data))
        specs = [TopicSpec(t, _type(full, t)) for t in topics]
        li = topics.index("/sensors/lvdt")
        msgs += [(li, int(t), d) for t, d in zip(run.stamp_ns[keep], lvdt)]
        msgs.sort(key=lambda m: m[1])
        bag = write_bag(tmp_path / "gap", specs, msgs)
        with pytest.raises(StepDataError, match=r"step 1 \(2 Hz\): /sensors/lvdt has 990 of the 1000 samples"):
            identify_bag(bag, IN, OUT)
        skipped = identify_bag(bag, IN, OUT, skip_bad_steps=True)
        assert skipped.complete_steps == [0] and [s.status for s in skipped.steps] == ["ok", "bad"]

    def test_a_tick_sent_twice_keeps_the_first_sample(self, tmp_path):
        """The compensator's stale watchdog re-sends a zero under the last sequence: it must not
        replace the sample computed for that reading (the one a lockstep plant applied)."""
        run = _twin_run([1.0, 2.0], settle_s=1.0)
        full = write_run_bag(tmp_path / "full", run)
        msgs, topics = [], []
        for ch, t, data in BagReader(full).messages():
            if ch.topic not in topics:
                topics.append(ch.topic)
            msgs.append((topics.index(ch.topic), t, data))
        i0 = int(np.searchsorted(run.sequence, run.steps[1].first_sequence))
        dup = slice(i0 + 100, i0 + 110)   # 10 ticks of step 1's window sent again as zeros, 0.5 ms later
        zeros = encode_series("ahis_msgs/msg/LvdtReading",
                              {"sequence": run.sequence[dup], "roll_angle_rad": np.zeros(10)}, {"header.frame_id": ""})
        li = topics.index("/sensors/lvdt")
        msgs += [(li, int(t) + 500_000, d) for t, d in zip(run.stamp_ns[dup], zeros)]
        msgs.sort(key=lambda m: m[1])
        bag = write_bag(tmp_path / "dup", [TopicSpec(t, _type(full, t)) for t in topics], msgs)
        clean, twice = identify_bag(full, IN, OUT), identify_bag(bag, IN, OUT)
        # exact: the same samples reach the same DFT
        assert_allclose(twice.table.response, clean.table.response, rtol=1e-12)

    def test_bag_without_markers_is_an_error(self, tmp_path):
        run = _twin_run([1.0], settle_s=0.5)
        rows = encode_series("ahis_msgs/msg/LvdtReading", {"sequence": run.sequence, "roll_angle_rad": run.response})
        bag = write_bag(tmp_path / "nomarkers", [TopicSpec("/sensors/lvdt", "ahis_msgs/msg/LvdtReading")],
                        [(0, int(t), d) for t, d in zip(run.stamp_ns, rows)])
        with pytest.raises(BagError, match="no step markers"):
            identify_bag(bag, OUT, OUT)


def _type(bag, topic):
    return BagReader(bag, []).channel(topic).type_name


def _ahis(*args):
    return subprocess.run([str(REPO / "bin" / "ahis"), *args], capture_output=True, text=True, timeout=300)


class TestCli:
    def test_identify_writes_csv_model_plot_and_report(self, twin_bag, tmp_path):
        bag, _ = twin_bag
        r = _ahis("identify", str(bag), "--input", IN, "--output", OUT, "--poles", "2", "--zeros", "1",
                  "--out", str(tmp_path / "out"), "--json")
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        import yaml
        model = yaml.safe_load(Path(out["model_yaml"]).read_text())
        assert model["input_unit"] == "kN·m" and model["output_unit"] == "mrad"
        assert len(model["tf"]["num"]) == 2 and len(model["tf"]["den"]) == 3 and model["tf"]["den"][0] == 1.0
        assert read_frf_csv(out["frf_csv"]).freq_hz.size == 20
        assert Path(out["bode_png"]).read_bytes()[:4] == b"\x89PNG"
        assert "FPE" in Path(out["report"]).read_text()

    def test_fit_json_has_the_issue_keys(self, shared_dir):
        r = _ahis("fit", str(shared_dir / "spec" / "data" / "actuator_displacement_to_roll.csv"),
                  "--poles", "2", "--zeros", "1", "--json")
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        assert {"num", "den", "fit_percent", "mse", "fpe", "stable"} <= set(out)
        assert out["den"][0] == 1.0 and len(out["num"]) == 2 and out["stable"] is True

    def test_fit_of_a_bad_csv_names_the_line(self, tmp_path):
        p = tmp_path / "bad.csv"
        p.write_text("freq_hz,magnitude_db,phase_deg\n1,2,3\n2,inf,4\n")
        r = _ahis("fit", str(p), "--poles", "1", "--zeros", "0")
        assert r.returncode == 1 and "bad.csv:3" in r.stderr

    def test_identify_of_a_missing_field_fails_with_a_message(self, twin_bag, tmp_path):
        bag, _ = twin_bag
        r = _ahis("identify", str(bag), "--input", IN, "--output", "/sensors/lvdt.nope", "--out", str(tmp_path))
        assert r.returncode == 1 and "no numeric field 'nope'" in r.stderr
