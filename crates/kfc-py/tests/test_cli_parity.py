"""The same run gives the same summary from Python as from `kfc run --json`."""

import json

import pytest

import kfc

TIMING = {"step_us_median", "step_us_p99", "step_us_max"}


def without_timing(summary):
    return {k: v for k, v in summary.items() if k not in TIMING}


CASES = [
    # (track, kind, speed, plant, runs, seed, extra CLI flags, extra Python kwargs)
    ("loop", "infeasible", 2.0, "kinematic", 1, 1, ["--no-noise"], {"no_noise": True}),
    ("figure8", "feasible", 4.0, "dynamic", 2, 7, [], {}),
    ("uloop", "feasible", 3.0, "dynamic", 1, 3, ["--start", "rest", "--amax", "0.5"], {"start": "rest", "amax": 0.5}),
]


@pytest.mark.parametrize("track,kind,speed,plant,runs,seed,flags,kwargs", CASES)
def test_run_matches_the_cli_json(kfc_cli, track, kind, speed, plant, runs, seed, flags, kwargs):
    cli = json.loads(
        kfc_cli(
            "--json", "run", "--track", track, "--kind", kind, "--speed", str(speed), "--plant", plant,
            "--runs", str(runs), "--seed", str(seed), *flags,
        )
    )
    py = kfc.run(track=track, kind=kind, speed=speed, plant=plant, runs=runs, seed=seed, **kwargs)
    assert set(py) == set(cli)
    assert without_timing(py) == without_timing(cli)


def test_run_takes_a_track_object_and_a_config_dict(kfc_cli, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[kfc]\nk1 = 2.0\nk2 = 1.0\n")
    cli = json.loads(
        kfc_cli("--json", "run", "--track", "loop", "--kind", "infeasible", "--speed", "2", "--plant", "kinematic",
                "--config", str(config))
    )
    py = kfc.run(track=kfc.Track.resolve("loop"), kind="infeasible", speed=2.0, plant="kinematic",
                 config={"kfc": {"k1": 2.0, "k2": 1.0}})
    assert without_timing(py) == without_timing(cli)
