"""Two processes, one run, on this machine (1 CPU device each, gloo): process 0 alone writes,
and the run starts from the same networks as a 1-process run. (A repeat for
bit-identity, a tolerance on the trained error and a killed worker were checked once:
docs/results.md, "Several processes, one run".)"""

import os

from conftest import SMALL_RUN
from grind_mjx.training.launch import (failure_excerpt, finish, launch,
                                       same_untrained_networks, same_untrained_validation,
                                       validation_rows)


def test_two_processes_train_one_run_written_by_process_0(request, tmp_path):
    run_dir = str(tmp_path / "run")
    results = finish(launch(run_dir, processes=2, devices_per_process=1,
                            workdir=str(tmp_path),
                            train_args=SMALL_RUN + ["--ppo.num_timesteps", "28160",
                                                    "--ppo.num_evals", "2"]), 900)
    for i, (rc, text) in enumerate(results):
        assert rc == 0, f"process {i} exited with {rc}\n{failure_excerpt(text)}"
    assert "quality bar" in results[0][1] and "quality bar" not in results[1][1]
    assert sorted(os.listdir(tmp_path)) == ["process0", "process1", "run"]
    assert not os.listdir(tmp_path / "process0") and not os.listdir(tmp_path / "process1")
    for name in ("config.json", "progress.csv", "policy.npz", "summary.json"):
        assert os.path.exists(os.path.join(run_dir, name)), name
    # brax initialises the networks from the seed alone: the untrained networks are the
    # 1-process, 2-device run's bit for bit, and their validation agrees to float rounding.
    # That run is asked for only now: it trains meanwhile on the other xdist worker.
    first_run = request.getfixturevalue("first_run")
    assert same_untrained_networks(run_dir, first_run[0])
    assert same_untrained_validation(run_dir, first_run[0])
    rows = validation_rows(run_dir)
    assert len(rows) == 2
