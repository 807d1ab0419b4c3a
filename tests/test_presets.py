"""Presets: named setups that set the defaults, under the command-line flags."""

import pytest

from grind_mjx import cli
from grind_mjx.training import presets
from grind_mjx.training.run_config import PPOConfig


def test_a_preset_sets_the_defaults_and_flags_override_it():
    gpu = presets.get("gpu")
    args = cli.parse_train_args(["--preset", "gpu", "--ppo.num_envs", "2048"], "")
    assert args.preset == "gpu" and args.ppo.num_envs == 2048  # the flag wins
    assert args.ppo.num_timesteps == gpu.ppo["num_timesteps"] != PPOConfig().num_timesteps
    assert cli.parse_train_args([], "").ppo == PPOConfig()  # "cpu" is the plain default


def test_every_preset_is_a_valid_config():
    for name, preset in presets.PRESETS.items():
        env, ppo = preset.configs()
        env.validate()
        ppo.validate(device_count=2)


@pytest.mark.parametrize("argv, message", [
    (["--preset", "laptop"], "--preset must be one of ['adaptive', 'cpu', 'follow', 'gpu', 'paper', 'removal', 'smoke'], got 'laptop'"),
    (["--preset"], "--preset must be one of ['adaptive', 'cpu', 'follow', 'gpu', 'paper', 'removal', 'smoke'], got no value"),
    (["--resume", "runs/x", "--preset", "gpu"], "--preset would change it"),
])
def test_bad_presets_exit_2_naming_the_presets(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        cli.parse_train_args(argv, "")
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_the_paper_preset_reads_the_papers_six_numbers():
    """The default observation is the history with a path preview; the paper's is the wrench."""
    env, _ = presets.get("paper").configs()
    assert env.observation_layout == ("Fx/F_max", "Fy/F_max", "Fz/F_max",
                                      "Tx/T_max", "Ty/T_max", "Tz/T_max")
