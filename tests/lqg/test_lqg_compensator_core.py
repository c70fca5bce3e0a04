"""Per-tick compensator and the parameter file (no ROS)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ahis_common.limits import MAX_CONTROLLER_MOTOR_SPEED_RAD_S, MAX_MOTOR_SPEED_RAD_S
from ahis_common.model_units import MOTOR_RAD_S_PER_COMMAND_UNIT
from ahis_common.paramfile import ParameterFileError
from ahis_lqg.core import compfile, presets
from ahis_lqg.core import compensator as core
from ahis_lqg.core.models import twin_channels
from ahis_lqg.core.predict import attenuation_at

TS = 1e-3


def lqg_comp(name="moderate", **cfg):
    law, _ = core.lqg_law_for(name, TS)
    c = core.build(cfg, TS, law)
    c.set_mode("lqg")
    c.arm(True)
    return c


def run_twin(comp, n, moment_knm):
    """Closed loop of the compensator core with the discretised twin (research units)."""
    pd = twin_channels().discrete(TS)
    x = np.zeros(pd.nstates)
    roll = np.empty(n)
    for k in range(n):
        roll[k] = float((pd.C @ x)[0])
        res = comp.tick_si(roll[k] * 1e-3)
        x = pd.A @ x + pd.B[:, 0] * res.command_model + pd.B[:, 1] * moment_knm(k * TS)
    return roll


class TestTick:
    def test_matches_the_linear_compensator_model_when_unsaturated(self):
        d = presets.preset_design("moderate")
        Ac, Bc, Cc, Dc = d.compensator_ss()
        comp = lqg_comp(bumpless_s=0.0)
        rng = np.random.default_rng(1)
        y = rng.normal(0, 0.5, 300)  # mrad
        xs = np.zeros((Ac.shape[0], 1))
        for yk in y:
            u_ref = float((Cc @ xs + Dc * yk)[0, 0])
            xs = Ac @ xs + Bc * yk
            applied, *_ = comp.tick(yk)
            assert applied == pytest.approx(u_ref, rel=1e-9, abs=1e-12)

    def test_units_convert_at_the_edges(self):
        comp = lqg_comp(bumpless_s=0.0)
        ref = lqg_comp(bumpless_s=0.0)
        r = comp.tick_si(2e-3)             # 2 mrad
        u_model, *_ = ref.tick(2.0)
        assert r.motor_speed_rad_s == pytest.approx(u_model * MOTOR_RAD_S_PER_COMMAND_UNIT, rel=1e-12)

    def test_command_never_exceeds_the_controller_limit_and_saturation_is_counted(self):
        comp = lqg_comp(bumpless_s=0.0)
        peak = 0.0
        for _ in range(50):
            r = comp.tick_si(1.0)   # 1 rad: absurd roll drives the law far past the limit
            peak = max(peak, abs(r.motor_speed_rad_s))
        # the clamp is the controller's (below the safety trip level), not the rig's flow limit
        assert peak == pytest.approx(MAX_CONTROLLER_MOTOR_SPEED_RAD_S, rel=1e-12)
        assert peak < MAX_MOTOR_SPEED_RAD_S
        assert comp.saturation_count > 0

    def test_estimator_is_fed_the_applied_command(self):
        comp = lqg_comp(bumpless_s=0.0)
        law = comp.laws["lqg"]
        comp.tick_si(1.0)
        applied = comp._last_applied
        expected = law.Ad @ law.x_post + law.Bd * applied + law.Lw * law._e
        np.testing.assert_allclose(law.x_prior, expected, rtol=1e-15)

    def test_nan_measurement_gives_zero_command_and_is_counted(self):
        comp = lqg_comp()
        comp.tick_si(1e-3)
        r = comp.tick_si(math.nan)
        assert r.motor_speed_rad_s == 0.0 and r.nan_measurement
        assert comp.nan_count == 1
        assert np.all(np.isfinite(comp.state_estimate))

    def test_disarmed_commands_zero_but_the_estimator_keeps_tracking(self):
        comp = lqg_comp()
        comp.arm(False)
        x0 = comp.state_estimate.copy()
        r = comp.tick_si(3e-3)
        assert r.motor_speed_rad_s == 0.0
        assert not np.allclose(comp.state_estimate, x0)

    def test_passive_mode_applies_excitation_only(self):
        law, _ = core.lqg_law_for("moderate", TS)
        comp = core.build({}, TS, law)
        r = comp.tick_si(5e-3, excitation_rad_s=2.0)
        assert r.motor_speed_rad_s == pytest.approx(2.0, rel=1e-12)
        assert r.excitation_rad_s == 2.0

    def test_tripped_safety_disarms_and_refuses_arming(self):
        comp = lqg_comp()
        comp.trip(True)
        assert not comp.armed
        with pytest.raises(core.CompensatorError, match="tripped"):
            comp.arm(True)
        assert comp.tick_si(1e-3, 3.0).motor_speed_rad_s == 0.0

    def test_mode_change_is_bumpless(self):
        comp = lqg_comp(bumpless_s=0.05)
        rng = np.random.default_rng(2)
        out = []
        for k in range(400):
            if k == 200:
                comp.set_mode("integral")
            out.append(comp.tick_si(1e-3 * np.sin(0.02 * k) + rng.normal(0, 1e-6)).motor_speed_rad_s)
        steps = np.abs(np.diff(out))
        assert steps[199] < 5 * np.median(steps[150:199]) + 1e-9

    def test_unknown_mode_is_an_error_and_nothing_changes(self):
        comp = lqg_comp()
        with pytest.raises(core.CompensatorError, match="unknown mode"):
            comp.set_mode("turbo")
        assert comp.mode == "lqg"

    def test_a_new_lqg_law_does_not_stand_in_for_a_missing_law_of_another_mode(self):
        comp = lqg_comp()
        comp.laws["integral"] = None
        with pytest.raises(core.CompensatorError, match="no law configured"):
            comp.set_mode("integral", core.lqg_law_for("aggressive", TS)[0])
        assert comp.mode == "lqg"

    def test_physical_lqr_preset_is_refused_with_its_reason(self):
        with pytest.raises(core.CompensatorError, match="displacement"):
            core.lqg_law_for("physical_lqr", TS)

    def test_limit_above_the_controller_limit_is_rejected(self):
        with pytest.raises(core.CompensatorError, match="MAX_CONTROLLER_MOTOR_SPEED_RAD_S"):
            core.Compensator(None, None, None, TS, max_motor_speed_rad_s=MAX_CONTROLLER_MOTOR_SPEED_RAD_S * 1.01)

    def test_the_smallest_of_rig_node_config_and_compensator_file_limits_is_in_force(self, tmp_path):
        d = presets.preset_design("moderate", ts=TS)
        path = compfile.write(d, tmp_path / "c.yaml")
        text = path.read_text().replace(f"max_motor_speed_rad_s: {MAX_CONTROLLER_MOTOR_SPEED_RAD_S!r}",
                                        "max_motor_speed_rad_s: 100.0")
        assert "max_motor_speed_rad_s: 100.0" in text
        path.write_text(text)
        law, info = core.lqg_law_for(str(path), TS)
        assert core.build({}, TS, law, info).max_motor_speed_rad_s == 100.0           # the file's
        assert core.build({"max_motor_speed_rad_s": 50.0}, TS, law, info).max_motor_speed_rad_s == 50.0
        assert core.build({}, TS, law).max_motor_speed_rad_s == MAX_CONTROLLER_MOTOR_SPEED_RAD_S
        comp = core.build({}, TS, law, info)
        comp.set_mode("lqg")
        comp.arm(True)
        assert max(abs(comp.tick_si(1.0).motor_speed_rad_s) for _ in range(50)) == pytest.approx(100.0)

    def test_a_file_limit_above_the_controller_limit_is_refused_on_load(self, tmp_path):
        d = presets.preset_design("moderate", ts=TS)
        path = compfile.write(d, tmp_path / "c.yaml")
        path.write_text(path.read_text().replace(f"max_motor_speed_rad_s: {MAX_CONTROLLER_MOTOR_SPEED_RAD_S!r}",
                                                 f"max_motor_speed_rad_s: {MAX_MOTOR_SPEED_RAD_S!r}"))
        with pytest.raises(ParameterFileError, match="max_motor_speed_rad_s"):
            compfile.load(path)


class TestClosedLoopOnTheTwin:
    @pytest.mark.parametrize("name", ["moderate", "aggressive"])
    def test_resonant_sine_attenuation_matches_prediction_within_0_1_db(self, name):
        # same discrete loop as the prediction, so only the finite record (transient) differs
        f_hz = 2.1
        n = 12000
        def moment(t):
            return 0.05 * math.sin(2 * math.pi * f_hz * t)
        roll_open = run_twin(core.build({}, TS, core.lqg_law_for(name, TS)[0]), n, moment)
        roll_closed = run_twin(lqg_comp(name), n, moment)
        tail = slice(n - 4762, n)  # 10 periods of 2.1 Hz after the transient
        att = 20 * np.log10(np.ptp(roll_open[tail]) / np.ptp(roll_closed[tail]))
        law = presets.preset_design(name)
        assert att == pytest.approx(attenuation_at(twin_channels(), law.compensator_ss(), TS, f_hz), abs=0.1)


class TestParameterFile:
    def test_written_file_loads_back_to_the_same_matrices(self, tmp_path):
        d = presets.preset_design("aggressive")
        p = compfile.load(compfile.write(d, tmp_path / "c.yaml"))
        np.testing.assert_array_equal(p["K"], d.K)
        np.testing.assert_array_equal(p["M"], d.M)
        assert p["provenance"]["preset"] == "aggressive"

    def _edit(self, tmp_path, old, new):
        path = compfile.write(presets.preset_design("moderate"), tmp_path / "c.yaml")
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))
        return path

    def test_nan_entry_is_rejected_with_the_key_and_line(self, tmp_path):
        path = compfile.write(presets.preset_design("moderate"), tmp_path / "c.yaml")
        lines = path.read_text().splitlines()
        i = next(j for j, line in enumerate(lines) if line.strip().startswith("K:"))
        lines[i + 1] = "  - - .nan"
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(ParameterFileError, match=r"c.yaml:\d+: key 'K'.*finite"):
            compfile.load(path)

    def test_wrong_shape_is_rejected(self, tmp_path):
        path = self._edit(tmp_path, "  K:\n  - - ", "  K:\n  - - 1.0\n    - ")
        with pytest.raises(ParameterFileError, match="shape"):
            compfile.load(path)

    def test_unstable_closed_loop_is_rejected(self, tmp_path):
        d = presets.preset_design("moderate")
        d.K = -d.K   # wrong feedback sign
        path = compfile.write(d, tmp_path / "c.yaml")
        with pytest.raises(ParameterFileError, match="unstable"):
            compfile.load(path)


def test_switching_between_presets_of_the_same_model_keeps_the_estimate():
    comp = lqg_comp("moderate")
    for k in range(100):
        comp.tick_si(1e-3 * math.sin(0.05 * k))
    x = comp.state_estimate.copy()
    comp.set_mode("lqg", core.lqg_law_for("aggressive", TS)[0])
    np.testing.assert_array_equal(comp.state_estimate, x)


def test_pid_prefilter_is_the_elliptic_1_hz_low_pass():
    import scipy.signal as sig
    pid = core.PidLaw(1.0, 10.0, 0.1, TS)
    _, h = sig.sosfreqz(pid.sos, worN=[0.3, 0.9], fs=1 / TS)
    db = 20 * np.log10(np.abs(h))
    assert np.all(db > -0.1 - 1e-6) and np.all(db < 1e-6)   # 0.1 dB pass-band ripple up to the 1 Hz cut-off
    _, hs = sig.sosfreqz(pid.sos, worN=np.linspace(30.0, 499.0, 200), fs=1 / TS)
    assert np.max(20 * np.log10(np.abs(hs))) < -40.0 + 0.01   # 40 dB equiripple stop band (our choice)


def test_pid_derivative_terms_amplify_sensor_noise_far_more_than_integral():
    # RIG.md §7/§9: the s and s² terms destroy a 30 dB-SNR signal at 1 kHz
    rng = np.random.default_rng(0)
    noise_mrad = rng.normal(0, 0.19, 3000)
    pid = core.PidLaw(1.0, 10.0, 0.1, TS)
    integ = core.PidLaw(0.0, 10.0, 0.0, TS)
    u_pid = np.array([pid.update(v) for v in noise_mrad])[1000:]
    u_int = np.array([integ.update(v) for v in noise_mrad])[1000:]
    assert np.std(u_pid) > 10 * np.std(u_int)


def test_dropped_samples_destabilise_the_idle_armed_loop_unless_the_estimator_steps_through_gaps():
    """Issue 14's idle rig at 10.8 bar: 35 % of the frames dropped in bursts (the separate layout
    under load). Stepping the estimator once per frame received makes its model time lag the
    plant's and the loop diverges; stepping it through each gap keeps the idle loop quiet.
    Delay alone (25 ms, the measured p99) does not. Bounds: the safety monitor's warning level
    (80 % of the 28 bar limit) — the diverging run passes it within 10 s, the others stay two
    orders of magnitude below it (0.04-0.3 bar in benchmarks/loop_delay_drop_study.py)."""
    from ahis_common import limits as L
    from ahis_lqg.core.transport_faults import idle_armed_run
    warn = L.WARN_FRACTION * L.limit_value("differential_pressure")
    lagging = idle_armed_run(10.0, drop_fraction=0.35, burst_ticks=20, predict_through=False)
    stepped = idle_armed_run(10.0, drop_fraction=0.35, burst_ticks=20, predict_through=True)
    delayed = idle_armed_run(10.0, delay_ticks=25)
    # a backlog answered at its newest reading only, every reading taken into the estimator
    backlog = idle_armed_run(10.0, answer_every=10)
    assert backlog.differential_pressure_peak_pa < 0.1 * warn
    assert lagging.dropped_ticks > 0.25 * 10_000
    assert lagging.differential_pressure_peak_pa > warn
    assert stepped.differential_pressure_peak_pa < 0.1 * warn
    assert delayed.differential_pressure_peak_pa < 0.1 * warn


@pytest.mark.parametrize("kwargs,needle", [({"answer_every": 0}, "answer_every"), ({"delay_ticks": -1}, "delay_ticks"),
                                           ({"drop_fraction": 1.0}, "drop_fraction")])
def test_transport_fault_study_refuses_a_meaningless_fault_with_its_name(kwargs, needle):
    from ahis_lqg.core.transport_faults import idle_armed_run
    with pytest.raises(ValueError, match=needle):
        idle_armed_run(0.01, **kwargs)
