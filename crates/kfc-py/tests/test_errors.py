"""Bad inputs raise clear exceptions: the core's message, in its own class under KfcError."""

import math

import pytest

import kfc


def test_every_error_is_a_kfc_error_and_a_value_error():
    for cls in (kfc.TrackError, kfc.TrajectoryError, kfc.SettingsError, kfc.StepError, kfc.SimError, kfc.LogError):
        assert issubclass(cls, kfc.KfcError)
    assert issubclass(kfc.KfcError, ValueError)


def test_bad_track_file_names_file_and_line(tmp_path):
    f = tmp_path / "bad_centerline.csv"
    f.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,1,1\n1,0,1,1\n1,x,1,1\n")
    with pytest.raises(kfc.TrackError, match=r"bad_centerline\.csv:4: field 2 \(`y_m`\) is not a number: `x`"):
        kfc.Track.load(f)
    with pytest.raises(kfc.TrackError, match=r"mine\.csv:2: 3 field\(s\)"):
        kfc.Track.parse("0,0,1,1\n1,0,1\n", file="mine.csv")


def test_unknown_track_lists_the_builtins():
    with pytest.raises(kfc.TrackError, match="unknown track; built-in tracks are loop, figure8, uloop"):
        kfc.Track.resolve("no-such-track", tracks_dir=None)


def test_bad_settings_name_the_field():
    with pytest.raises(kfc.SettingsError, match=r"settings\.k5: unknown field `k5`"):
        kfc.Kfc(settings={"k5": 1.0})
    with pytest.raises(kfc.SettingsError, match=r"settings\.k1: invalid type: string"):
        kfc.Kfc(settings={"k1": "fast"})
    with pytest.raises(kfc.SettingsError, match=r"setting `k2` must be finite and > 0"):
        kfc.Kfc(settings={"k2": -1.0})
    with pytest.raises(kfc.SettingsError, match=r"vehicle parameter `lr_m` must be finite and > 0"):
        kfc.Kfc(params={"lr_m": -0.1})
    with pytest.raises(kfc.SettingsError, match=r"config\.vehicle\.mass: unknown field `mass`"):
        kfc.run("loop", "infeasible", 2.0, config={"vehicle": {"mass": 3.0}})
    with pytest.raises(kfc.SettingsError, match=r"run setting `rate_hz`"):
        kfc.run("loop", "infeasible", 2.0, config={"run": {"rate_hz": 0.0}})


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(kfc.SettingsError, match=r"unknown controller `pid` \(one of kfc"):
        kfc.controller("pid")
    with pytest.raises(kfc.SettingsError, match=r"unknown plant `boat`"):
        kfc.Plant("boat")
    with pytest.raises(kfc.SettingsError, match=r"unknown trajectory kind `fast`"):
        kfc.run("loop", "fast", 2.0)
    with pytest.raises(kfc.SettingsError, match=r"mode: unknown variant `reverse`"):
        kfc.Plant("kinematic").advance(1.0, 0.0, 0.01, mode="reverse")


def test_bad_trajectory_settings_raise_trajectory_error():
    track = kfc.Track.resolve("loop")
    with pytest.raises(kfc.TrajectoryError, match=r"`speed_mps` must be finite and > 0"):
        kfc.Trajectory.infeasible(track, -1.0)
    with pytest.raises(kfc.SettingsError, match=r"settings\.vmax: unknown field"):
        kfc.Trajectory.feasible(track, settings={"vmax": 3.0})


def test_non_finite_state_raises_step_error():
    ref = kfc.Trajectory.infeasible(kfc.Track.resolve("loop"), 2.0)
    with pytest.raises(kfc.StepError, match="measured state is not finite"):
        kfc.Kfc().step(0.0, math.nan, 0.0, 0.0, 1.0, ref)


def test_missing_log_names_the_file(tmp_path):
    with pytest.raises(kfc.LogError, match="nothing.mcap"):
        kfc.read_log(tmp_path / "nothing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(kfc.LogError, match="junk.mcap"):
        kfc.read_log(junk)
