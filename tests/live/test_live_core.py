"""ahis_live's pure cores without ROS: decimation, display rates, CDR stamps, origin policy, page config."""
from __future__ import annotations

import math
import struct

import pytest

from ahis_common import limits as L
from ahis_common.topics import TICK_PERIOD_S, TOPICS, topic
from ahis_live.core.cdr import CdrError, leading_stamp_ns
from ahis_live.core.decimate import Decimator, RateSpecError, is_tick_stream, rate_plan
from ahis_live.core.origin import OriginConfigError, OriginPolicy, parse_origins
from ahis_live.core.page import scope_config, urls

TICK_NS = round(TICK_PERIOD_S * 1e9)


def kept_ticks(dec: Decimator, ticks) -> list[int]:
    return [k for k in ticks if dec.keep(k * TICK_NS)]


class TestDecimator:
    def test_keeps_one_sample_per_period_of_sample_time(self):
        kept = kept_ticks(Decimator(100.0), range(0, 5000))
        assert len(kept) == 500 and set(b - a for a, b in zip(kept, kept[1:])) == {10}

    def test_two_streams_at_the_same_rate_keep_the_same_ticks(self):
        a, b = Decimator(100.0), Decimator(100.0)
        # after each stream's first sample, both sit on the same 10 ms grid
        assert kept_ticks(a, range(3, 2000))[1:] == kept_ticks(b, range(7, 2000))[1:]

    def test_rate_that_does_not_divide_the_tick_rate_holds_on_average(self):
        kept = kept_ticks(Decimator(300.0), range(0, 10000))
        assert len(kept) == pytest.approx(3000, abs=1)       # 10 s at 300 Hz, ±1 for the edges

    def test_lost_sample_shifts_one_kept_sample_not_the_grid(self):
        ticks = [k for k in range(0, 1000) if k != 500]
        kept = kept_ticks(Decimator(100.0), ticks)
        assert 501 in kept and 510 in kept and len(kept) == 100

    def test_full_rate_keeps_every_sample(self):
        assert kept_ticks(Decimator(None), range(100)) == list(range(100))

    def test_clock_reset_restarts_the_grid(self):
        dec = Decimator(100.0)
        kept_ticks(dec, range(5000, 6000))
        assert kept_ticks(dec, range(0, 100)) == list(range(0, 100, 10))

    @pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, math.inf])
    def test_refuses_a_non_positive_or_non_finite_rate(self, bad):
        with pytest.raises(RateSpecError, match="positive"):
            Decimator(bad)


class TestRatePlan:
    def test_default_decimates_tick_streams_only(self):
        plan = rate_plan(100.0)
        for t in TOPICS.values():
            assert plan.rate(t.name) == (100.0 if is_tick_stream(t) else None), t.name
        assert is_tick_stream(topic("lvdt")) and not is_tick_stream(topic("safety_status"))

    def test_per_topic_rates_by_name_or_key_and_full(self):
        plan = rate_plan(100.0, "/sensors/pressure=25, adc=full ,sweep_progress=2")
        assert plan.rate("/sensors/pressure") == 25.0
        assert plan.rate("/rig/adc") is None
        assert plan.rate("/experiment/progress") == 2.0
        assert plan.rate("/sensors/lvdt") == 100.0

    @pytest.mark.parametrize("spec, match", [
        ("/sensors/nope=10", "unknown topic '/sensors/nope'"),
        ("/sensors/lvdt", "expected TOPIC=HZ"),
        ("/sensors/lvdt=fast", "not a number"),
        ("/sensors/lvdt=0", r"must be in \(0, 1000\]"),
        ("/sensors/lvdt=2000", r"must be in \(0, 1000\]"),
    ])
    def test_bad_entries_are_refused_with_the_entry_named(self, spec, match):
        with pytest.raises(RateSpecError, match=match):
            rate_plan(100.0, spec)

    def test_bad_default_rate_is_refused(self):
        with pytest.raises(RateSpecError, match="display_rate_hz"):
            rate_plan("-1")


def cdr(sec: int, nanosec: int, little: bool = True, tail: bytes = b"\x01\x00\x00\x00\x00\x00\x00\x00") -> bytes:
    head = b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00"
    return head + struct.pack("<iI" if little else ">iI", sec, nanosec) + tail


class TestLeadingStamp:
    def test_little_and_big_endian(self):
        assert leading_stamp_ns(cdr(12, 345_000_000)) == 12_345_000_000
        assert leading_stamp_ns(cdr(12, 345_000_000, little=False)) == 12_345_000_000

    def test_too_short_unknown_encapsulation_and_bad_nanoseconds_are_errors(self):
        with pytest.raises(CdrError, match="too short"):
            leading_stamp_ns(b"\x00\x01\x00\x00\x01")
        with pytest.raises(CdrError, match="encapsulation"):
            leading_stamp_ns(b"\x07\x07" + cdr(1, 0)[2:])
        with pytest.raises(CdrError, match="nanosec"):
            leading_stamp_ns(cdr(1, 1_500_000_000))


class TestOriginPolicy:
    PORT = 8765

    def check(self, policy, websocket=True, **headers):
        return policy.check({k.replace("_", "-"): v for k, v in headers.items()}, self.PORT, websocket)

    def test_own_origin_and_the_foxglove_app_are_allowed(self):
        p = OriginPolicy()
        assert self.check(p, host="127.0.0.1:8765", origin="http://127.0.0.1:8765").allowed
        assert self.check(p, host="localhost:8765", origin="http://localhost:8765").allowed
        assert self.check(p, host="127.0.0.1:8765", origin="https://app.foxglove.dev").allowed

    def test_clients_without_origin_are_allowed(self):
        assert self.check(OriginPolicy(), host="127.0.0.1:8765").allowed

    @pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://127.0.0.1:9999",
                                        "https://app.foxglove.dev.evil.example", "http://localhost:8765"])
    def test_other_origins_are_refused(self, origin):
        v = self.check(OriginPolicy(), host="127.0.0.1:8765", origin=origin)
        assert not v.allowed and v.status == 403 and "not allowed" in v.reason

    def test_host_of_another_name_is_refused(self):   # DNS rebinding
        v = self.check(OriginPolicy(), host="rebind.evil.example:8765", origin="http://rebind.evil.example:8765")
        assert not v.allowed and v.status == 421

    def test_bound_to_every_interface_a_name_is_refused_unless_allowed_and_an_ip_is_taken(self):
        p = OriginPolicy("0.0.0.0")
        v = self.check(p, host="rebind.evil.example:8765", origin="http://rebind.evil.example:8765")
        assert not v.allowed and v.status == 421 and "--allow-origin" in v.reason   # DNS rebinding
        assert self.check(p, host="192.168.1.20:8765", origin="http://192.168.1.20:8765").allowed
        assert self.check(p, host="[fe80::1]:8765", origin="http://[fe80::1]:8765").allowed
        named = OriginPolicy("0.0.0.0", parse_origins("http://lab-pc:8765"))
        assert self.check(named, host="lab-pc:8765", origin="http://lab-pc:8765").allowed

    def test_missing_host_is_refused(self):
        assert not self.check(OriginPolicy()).allowed

    def test_cross_site_subresource_is_refused_but_navigation_is_not(self):
        p = OriginPolicy()
        assert not self.check(p, websocket=False, host="127.0.0.1:8765", sec_fetch_site="cross-site",
                              sec_fetch_mode="no-cors", sec_fetch_dest="script").allowed
        assert self.check(p, websocket=False, host="127.0.0.1:8765", sec_fetch_site="cross-site",
                          sec_fetch_mode="navigate").allowed

    def test_explicit_address_names_the_server_and_extra_origins_replace_the_default(self):
        p = OriginPolicy("192.168.1.20", parse_origins("http://lab-pc:3000"))
        assert self.check(p, host="192.168.1.20:8765", origin="http://192.168.1.20:8765").allowed
        assert self.check(p, host="192.168.1.20:8765", origin="http://lab-pc:3000").allowed
        assert not self.check(p, host="192.168.1.20:8765", origin="https://app.foxglove.dev").allowed

    @pytest.mark.parametrize("bad", ["app.foxglove.dev", "ftp://x", "https://a.example/path", "https://"])
    def test_malformed_allowed_origin_is_refused(self, bad):
        with pytest.raises(OriginConfigError, match="scheme://host"):
            parse_origins(bad)


class TestPageConfig:
    def test_limit_lines_come_from_ahis_common_limits(self):
        cfg = scope_config(0.9, 100.0)
        rpm = 60 / (2 * math.pi)
        ms, dp = cfg["motor_speed_rpm"], cfg["differential_pressure_bar"]
        assert ms["clamp"] == pytest.approx(L.MAX_CONTROLLER_MOTOR_SPEED_RAD_S * rpm)
        assert ms["limit"] == pytest.approx(L.MAX_MOTOR_SPEED_RAD_S * rpm)
        assert ms["warn"] < ms["clamp"] < ms["trip"] < ms["limit"]       # the ordering ARCHITECTURE.md promises
        assert dp["limit"] == pytest.approx(L.LIMIT_BY_NAME["differential_pressure"].limit / L.BAR_TO_PA)
        assert dp["warn"] == pytest.approx(L.WARN_FRACTION * dp["limit"])
        assert cfg["channels"]["lvdt"] == topic("lvdt").name

    def test_urls_name_the_bound_address_and_encode_the_foxglove_data_source(self):
        u = urls("127.0.0.1", 8765)
        assert u.page == "http://127.0.0.1:8765/" and u.websocket == "ws://127.0.0.1:8765"
        assert u.foxglove.startswith("https://app.foxglove.dev/") and "ds.url=ws%3A%2F%2F127.0.0.1%3A8765" in u.foxglove
        assert urls("0.0.0.0", 9000).page == "http://127.0.0.1:9000/"
