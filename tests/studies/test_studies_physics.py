"""Physics of the simulated scenarios on the plant and LQG cores (no ROS)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytest.importorskip("ahis_plant_sim.core.physical")
pytest.importorskip("ahis_lqg.core.presets")

from ahis_plant_sim.core import physical  # noqa: E402
from ahis_plant_sim.core.parameters import RigParameters  # noqa: E402

from ahis_studies.core import peaks, runner, systems  # noqa: E402
from ahis_studies.core.scenarios import ScenarioSettings, build_scenario  # noqa: E402
from ahis_studies.core.study import run_study  # noqa: E402

P = RigParameters()


def _scenario(name: str, duration: float | None = None, **kw):
    s = ScenarioSettings(**kw)
    if duration is not None:
        s = dataclasses.replace(s, durations={**s.durations, name: duration})
    return build_scenario(name, body_mass=P.m_s, cg_height=P.h, half_track=P.b,
                          resonance_rad_s=systems.passive_roll_resonance(P), settings=s)


def _static_roll_per_roll_force(stiffness: np.ndarray) -> float:
    """φ_s per unit f_r from K x = G2 f_r (statics of eq 4.7 / 4.42), φ_s = (x4 − x3)/(2b)."""
    hc = physical.half_car_matrices(P)
    x = np.linalg.solve(stiffness, hc.G2[:, 0])
    return (x[3] - x[2]) / (2 * P.b)


@pytest.fixture(scope="module")
def long_step():
    # 40 s: the slowest excited mode (≈ −0.43 1/s) has decayed to e^-17 of its start
    return _scenario("step", duration=40.0)


class TestStaticRoll:
    def test_passive_his_reduces_static_roll_by_the_ratio_of_roll_stiffnesses(self, long_step):
        hc, cp = physical.half_car_matrices(P), physical.coupling_matrices(P)
        expected_ratio = _static_roll_per_roll_force(hc.K - cp.K_h1) / _static_roll_per_roll_force(hc.K)
        conv = runner.simulate_open(systems.conventional(P), long_step)
        his = runner.simulate_open(systems.passive_his(P), long_step)
        assert 0 < expected_ratio < 1  # the HIS stiffens roll
        # settled to e^-17: the residual transient is far below the 1e-6 tolerance
        assert_allclose(his.roll_angle[-1] / conv.roll_angle[-1], expected_ratio, rtol=1e-6)

    def test_static_roll_equals_roll_force_over_the_model_roll_stiffness(self, long_step):
        his = runner.simulate_open(systems.passive_his(P), long_step)
        f_r = long_step.roll_force[-1]
        assert_allclose(his.roll_angle[-1], f_r / systems.roll_stiffness(P, "passive HIS"), rtol=1e-6)


class TestActiveStep:
    def test_physical_lqr_has_no_overshoot_on_the_roll_force_step(self, long_step):
        res = runner.simulate_open(systems.active_his_physical_lqr(P), long_step)
        final = res.roll_angle[-1]
        assert final > 0
        # no overshoot: the peak does not pass the settled value by more than 0.1 % (float/settling margin)
        assert np.max(res.roll_angle) <= final * 1.001
        passive = runner.simulate_open(systems.passive_his(P), long_step)
        assert np.max(passive.roll_angle) > 1.5 * passive.roll_angle[-1]  # the passive one does overshoot

    def test_physical_lqr_reduces_static_roll_below_the_passive_his(self, long_step):
        act = runner.simulate_open(systems.active_his_physical_lqr(P), long_step)
        his = runner.simulate_open(systems.passive_his(P), long_step)
        assert act.roll_angle[-1] < 0.5 * his.roll_angle[-1]

    def test_moderate_lqg_with_the_actuator_chain_removes_the_static_roll(self):
        from ahis_studies.core.study import run_system
        res = run_system("moderate", P, _scenario("step", duration=10.0))
        # the actuator integrates motor speed: the loop drives the roll back towards zero
        assert abs(res.roll_angle[-1]) < 0.05 * np.max(np.abs(res.roll_angle))
        assert np.max(np.abs(res.actuator_displacement)) <= 0.1  # never past the ±100 mm end stop


    def test_per_tick_lqg_is_clamped_as_the_node_clamps_it_below_the_rig_limit(self):
        from ahis_common.limits import MAX_CONTROLLER_MOTOR_SPEED_RAD_S, MAX_MOTOR_SPEED_RAD_S
        from ahis_studies.core.study import run_system
        # 1 g step: far more than the actuator can counter, so the command is clamped
        res = run_system("moderate", P, _scenario("step", lateral_acceleration=9.81))
        assert any("clamped at the compensator's limit" in n for n in res.notes), res.notes
        assert not any("saturated at the rig limit" in n for n in res.notes), res.notes
        motor = res.monitored()["motor_speed"]
        # first-order drive filter of a clipped command: bounded by the clip (1e-9 relative rounding)
        assert MAX_CONTROLLER_MOTOR_SPEED_RAD_S < MAX_MOTOR_SPEED_RAD_S
        assert np.max(np.abs(motor)) <= MAX_CONTROLLER_MOTOR_SPEED_RAD_S * (1 + 1e-9)
        assert np.max(np.abs(res.actuator_displacement)) <= 0.1 + 1e-12


    def test_the_node_configuration_s_clamp_and_fade_in_reach_the_study(self):
        from ahis_lqg.core.compensator import installed_config
        from ahis_studies.core.study import LqgTickCompensator
        sc = _scenario("step", lateral_acceleration=9.81)
        cfg = {**installed_config(), "max_motor_speed_rad_s": 5.0}
        res = runner.simulate_closed(systems.active_his_with_actuator_chain(P, "clamped"), sc,
                                     LqgTickCompensator("moderate", node_config=cfg))
        # the drive filter of a command clipped at 5 rad/s: bounded by it (1e-9 relative rounding),
        # and a 1 g step holds the command at the clip long enough to come within 10 % of it
        motor = np.max(np.abs(res.monitored()["motor_speed"]))
        assert 0.9 * 5.0 < motor <= 5.0 * (1 + 1e-9)
        assert any("±5 rad/s" in n for n in res.notes), res.notes


class TestEnergy:
    @pytest.mark.parametrize("factory", [systems.conventional, systems.passive_his], ids=["conventional", "passive"])
    def test_passive_systems_never_return_more_energy_than_the_roll_force_put_in(self, factory):
        sc = _scenario("sine-resonant")
        res = runner.simulate_open(factory(P), sc)
        # power of f_r: −f_r·ẋ3 + f_r·ẋ4 = f_r·2b·φ̇_s; from rest, passivity ⇒ ∫ power dt ≥ 0 at all t
        power = sc.roll_force * 2 * P.b * res.roll_rate
        work = np.cumsum(power) * 1e-3
        scale = np.max(np.abs(work))
        assert scale > 0
        assert np.min(work) >= -1e-3 * scale  # rectangle-rule integration error margin

    def test_free_decay_after_a_sine_loses_energy(self):
        # the roll force is switched off after one second: the roll motion then decays
        sc = _scenario("sine-1hz", duration=8.0)
        sc = dataclasses.replace(sc, roll_force=np.where(sc.time < 1.0, sc.roll_force, 0.0))
        res = runner.simulate_open(systems.passive_his(P), sc)
        early = np.max(np.abs(res.roll_angle[(sc.time > 1.0) & (sc.time < 2.0)]))
        late = np.max(np.abs(res.roll_angle[sc.time > 7.0]))
        assert late < 0.5 * early


class TestResonanceAndScaling:
    def test_model_roll_resonance_is_close_to_the_source_value(self):
        # the source states 17.5 rad/s; 1 % covers the grid refinement and the stated 3 digits
        assert_allclose(systems.passive_roll_resonance(P), 17.5, rtol=0.01)

    def test_peaks_scale_linearly_with_the_lateral_acceleration(self):
        r1 = runner.simulate_open(systems.active_his_physical_lqr(P), _scenario("step", lateral_acceleration=1.0))
        r2 = runner.simulate_open(systems.active_his_physical_lqr(P), _scenario("step", lateral_acceleration=2.5))
        for a, b in zip(peaks.peak_table(r1), peaks.peak_table(r2)):
            # linear model: exact up to rounding; power = F_a·Δẋ_a is a product of two linear signals
            factor = 2.5 ** 2 if a.name == "mechanical_power" else 2.5
            assert_allclose(b.peak, factor * a.peak, rtol=1e-9)

    def test_road_runs_are_deterministic_per_seed(self):
        a = run_study("road", P, controller="passive", seed=4)
        b = run_study("road", P, controller="passive", seed=4)
        c = run_study("road", P, controller="passive", seed=5)
        assert np.array_equal(a.main.roll_angle, b.main.roll_angle)
        assert not np.allclose(a.main.roll_angle, c.main.roll_angle)


class TestCli:
    def test_simulate_writes_plots_and_tables(self, tmp_path):
        from ahis_bringup.cli.main import main
        rc = main(["simulate", "step", "--compare", "--out", str(tmp_path)])
        assert rc in (0, 1)  # 1 = a limit is exceeded (reported, not an error)
        names = {p.name for p in tmp_path.iterdir()}
        assert {"step_compare.png", "step_compare.md", "step_compare.csv"} <= names
        assert any(n.endswith("_peaks.md") for n in names) and any(n.endswith(".png") for n in names)
        assert "active HIS" in (tmp_path / "step_compare.md").read_text()

    def test_bad_parameter_file_is_rejected_with_file_and_line(self, tmp_path, capsys):
        from ahis_bringup.cli.main import main
        bad = tmp_path / "rig.yaml"
        bad.write_text("m_s: -3\n")
        assert main(["simulate", "step", "--params", str(bad), "--out", str(tmp_path)]) == 2
        assert "rig.yaml:1" in capsys.readouterr().err

    def test_unknown_controller_is_a_usage_error(self, tmp_path, capsys):
        from ahis_bringup.cli.main import main
        assert main(["simulate", "step", "--controller", "fuzzy", "--out", str(tmp_path)]) == 2
        assert "fuzzy" in capsys.readouterr().err

    def test_compensator_file_runs_like_its_preset(self, tmp_path):
        from ahis_lqg.core import compfile
        from ahis_lqg.core.presets import preset_design
        from ahis_studies.core.study import run_system
        path = compfile.write(preset_design("moderate"), tmp_path / "moderate.yaml")
        sc = _scenario("step")
        from_file = run_system(str(path), P, sc)
        from_preset = run_system("moderate", P, sc)
        # the file stores the matrices as YAML floats: identical runs up to print precision
        assert_allclose(from_file.roll_angle, from_preset.roll_angle, rtol=1e-6, atol=1e-9)

    def test_identified_twin_runs_the_lqg_and_refuses_the_road(self, tmp_path, capsys):
        from ahis_bringup.cli.main import main
        rc = main(["simulate", "sine-1hz", "--plant", "identified", "--controller", "moderate",
                   "--out", str(tmp_path)])
        assert rc in (0, 1)
        assert "twin" in (tmp_path / "sine-1hz_active_HIS_moderate_twin_peaks.md").read_text()
        assert main(["simulate", "road", "--plant", "identified", "--controller", "moderate",
                     "--out", str(tmp_path)]) == 2
        assert "road" in capsys.readouterr().err


def test_physical_lqr_is_designed_for_the_parameter_file_in_use():
    stiff = dataclasses.replace(P, k_s=30e3)
    d_default, d_stiff = systems.physical_lqr_for(P), systems.physical_lqr_for(stiff)
    assert not np.allclose(d_default.K, d_stiff.K)
    res = runner.simulate_open(systems.active_his_physical_lqr(stiff), _scenario("step", duration=10.0))
    assert np.max(res.roll_angle) <= res.roll_angle[-1] * 1.001  # still no overshoot
