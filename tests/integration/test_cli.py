"""The operator's command line, as real processes where it matters: every refusal of
scripts/run_swarm.sh is one line ``run_swarm: error: ...`` naming the option or field, exit
status 2, before anything starts; ``--help`` shows the defaults and the exit statuses; and
scripts/replay.sh refuses alike. Nothing here flies, so these run beside the missions."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from scripts.launch import main as launcher_main
from tests.integration.missions import launch

PREFIX = "run_swarm: error: "  # every refusal: one line, this prefix, exit status 2


@pytest.mark.parametrize("args, message", [
    (["--drones", "0"], "drones: 0 is outside the allowed range 1..64"),
    (["--drones", "x"], "--drones: invalid int value: 'x'"),
    (["--set", "sim.cmd_timeout_s=-1"], "sim.cmd_timeout_s: -1 is outside the allowed range"),
    (["--set", "sim.nonsense=1"], "sim.nonsense: unknown field"),
    (["--set", "nonsense"], "--set: expected FIELD=VALUE, got 'nonsense'"),
    (["--goto", "1,2"], "--goto: expected x,y,z"),
    (["--goto", "100,5,2"], "--goto: (100.0, 5.0) is outside the 30 x 30 m area"),
    (["--goto", "5,5,200"], "--goto: altitude 200 m is outside the allowed range 0.3..100"),
    (["--time-limit", "30"], "--time-limit: only with --goto"),
    (["--set", "forest.radius_min_m=0.5"], "forest.radius_min_m: 0.5 is larger than"),
    (["--set", "forest.width_m=5", "--set", "forest.height_m=5", "--set", "forest.trees=100"],
     "forest.trees: only "),  # the launcher grows the forest before starting anything
    (["--layout", "mesh"], "--layout: invalid choice: 'mesh'"),
    (["--bogus"], "--bogus: unknown option or argument (scripts/run_swarm.sh --help lists"),
    (["--allocator", "dfs"], "coverage.allocator: 'dfs' is not one of balanced, bfs"),
    (["--set", "coverage.altitude_m=1.0"], "coverage.altitude_m: at 1.0 m the detector sees"),
    (["--seed", "-1"], "seed: -1 is outside the allowed range 0..4294967295"),
    (["--realtime", "0"], "sim.realtime_factor: 0 is outside the allowed range 0.01..1000"),
    (["--mission", "a/b"], "name: 'a/b' must be 1-64 letters"),
    (["--scenario", "/no/such.toml"], "/no/such.toml: cannot read it: No such file"),
    (["--run-dir", "/proc/no/such"], "--run-dir /proc/no/such: No such file"),
    (["--gui"], "--gui: no display here"),
])
def test_bad_options_exit_2_naming_the_field(tmp_path, capsys, monkeypatch, args,
                                             message) -> None:
    """The launcher's own validation, called in-process (the next tests go through the
    shell script): one line with the one prefix, whoever refused (argparse or the project)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    run_dir = [] if "--run-dir" in args else ["--run-dir", str(tmp_path)]
    try:
        code = launcher_main([*args, "--no-dashboard", *run_dir])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(PREFIX + message) and err.count("\n") == 1, err
    assert not (tmp_path / "processes.json").exists()


def scenario_file(folder: Path, text: str) -> Path:
    path = folder / "scenario.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("args, message", [
    (["--set", "forest.trees=-5"], "forest.trees: -5 is outside the allowed range 0..100000"),
    (["--drones", "65"], "drones: 65 is outside the allowed range 1..64"),
    (["--layout", "mesh"],
     "--layout: invalid choice: 'mesh' (choose from 'peer', 'router', 'secure')"),
    (["--bogus", "3"], "--bogus 3: unknown option or argument"),
    (["--time-limit", "30"], "--time-limit: only with --goto"),
    (["--scenario", "SCENARIO"], "SCENARIO: forest.trees: -5 is outside the allowed range"),
])
def test_a_bad_option_through_run_swarm_exits_2_before_anything_starts(repo_root, tmp_path,
                                                                        args, message) -> None:
    scenario = str(scenario_file(tmp_path, "drones = 2\n[forest]\ntrees = -5\n"))
    args = [scenario if a == "SCENARIO" else a for a in args]
    proc = launch(repo_root, *args, "--run-dir", str(tmp_path / "run"))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.startswith(PREFIX + message.replace("SCENARIO", scenario)), err
    assert err.count("\n") == 1 and not out  # one line, nothing else
    assert not (tmp_path / "run").exists()


def test_run_swarm_help_shows_the_defaults_and_the_exit_statuses(repo_root) -> None:
    proc = launch(repo_root, "--help")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and not err
    text = " ".join(out.split())  # argparse wraps lines
    for default in ("number of scout drones (1..64, default 3)", "(default balanced)",
                    "(default: peer", "(default: runs/<time>-<mission>)", "(default 60;",
                    "(0..4294967295, default 0)", "(default 'default')"):
        assert default in text, default
    statuses = out[out.index("exit status:"):]
    for code in ("0", "1", "2", "3", "130"):
        assert f"\n  {code} " in statuses, code


@pytest.mark.parametrize("args, message", [
    (["/no/such/run"], "/no/such/run/recording.mcap: no such file"),
    (["RUN", "--speed", "-1"], "--speed -1.0: must be 0 or more"),
    (["RUN", "--mission", "a b"], "--mission 'a b'"),
])
def test_bad_replay_options_exit_2_naming_the_field(repo_root, tmp_path, args,
                                                    message) -> None:
    (tmp_path / "recording.mcap").write_bytes(b"")
    args = [str(tmp_path) if a == "RUN" else a for a in args]
    proc = subprocess.run([str(repo_root / "scripts" / "replay.sh"), *args], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
