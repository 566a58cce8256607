"""One output convention for every command: a short summary, ``--metrics FILE`` (JSON),
``--json`` (the same JSON on stdout), ``--version``, and progress bars only on a terminal."""

import fcntl
import json
import os
import pty
import struct
import subprocess
import sys
import termios

import pytest

#: Quick runs of each kind of command.
COMMANDS = {
    "sim": ["sim", "stand", "--duration", "0.5"],
    "design": ["design", "gearbox"],
    "study": ["study", "singularity", "--fast"],
    "plan-r1": ["plan", "r1", "--terrain", "step_up", "--jumps", "1", "--small",
                "--cells", "3", "--rings", "2", "--solver", "scip", "--polygon", "0",
                "--formulation", "bigm", "--flight-samples", "0",
                "--time-limit", "60"],  # a plan within the motors' speed: exit 0
    "bench": ["bench", "startup", "--quick"],
}


def panther(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "panther_drake.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, env=env)


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "PANTHER_PROGRESS"}
    env.update(extra)
    return env


@pytest.mark.parametrize("name", list(COMMANDS))
def test_json_equals_the_metrics_file_and_the_summary_is_short(tmp_path, name):
    both = panther(*COMMANDS[name], "--json", "--metrics", "m.json", cwd=tmp_path)
    assert both.returncode == 0, both.stderr
    printed = json.loads(both.stdout)  # stdout is the JSON alone
    assert printed == json.loads((tmp_path / "m.json").read_text())
    assert "metrics:" in both.stderr  # where the file went, on stderr with --json
    plain = panther(*COMMANDS[name], cwd=tmp_path)
    assert plain.returncode == 0, plain.stderr
    lines = plain.stdout.strip().splitlines()
    assert 1 <= len(lines) <= 15, plain.stdout
    with pytest.raises(json.JSONDecodeError):
        json.loads(plain.stdout)


def test_version_and_help_with_defaults(tmp_path):
    out = panther("--version", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("panther ")
    helped = panther("plan", "hybrid", "--help", cwd=tmp_path).stdout
    assert "(default: 30.0)" in helped and "``" not in helped
    bench_help = panther("bench", "micp", "--help", cwd=tmp_path).stdout
    assert "--time-limit" in bench_help and "--quick" in bench_help
    assert "--time-limit" not in panther("bench", "sim", "--help", cwd=tmp_path).stdout


def _run_on_a_terminal(args, env, cwd):
    """Runs the command with stderr on a pseudo-terminal; returns what it wrote there.
    (``cwd`` outside the repository: from its root, ``-m`` would import the source tree,
    which lacks the installed ``panther_drake.models``.)"""
    main_fd, child_fd = pty.openpty()
    fcntl.ioctl(child_fd, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "panther_drake.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=child_fd, env=env, cwd=cwd)
    os.close(child_fd)
    chunks = []
    while True:
        try:
            data = os.read(main_fd, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=300)
    os.close(main_fd)
    assert proc.returncode == 0
    return b"".join(chunks).decode(errors="replace")


def test_progress_bar_on_a_terminal_only(tmp_path):
    args = ["sim", "stand", "--duration", "1.0"]
    shown = _run_on_a_terminal(args, _env(), tmp_path)
    assert "simulating" in shown and "%|" in shown
    assert "%|" not in _run_on_a_terminal([*args, "--quiet"], _env(), tmp_path)
    piped = panther(*args, cwd=tmp_path, env=_env())
    assert "%|" not in piped.stderr and "simulating" not in piped.stderr
    forced = panther(*args, cwd=tmp_path, env=_env(PANTHER_PROGRESS="1"))
    assert "%|" in forced.stderr


def test_bench_sim_quick_profiles_the_stack(tmp_path):
    """``bench sim --quick``: the trot-walk stack's CPU per step over the plant's, and the
    per-system breakdown that explains it, from a short run that did not fall."""
    out = panther("bench", "sim", "--quick", "--duration", "0.3", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    sim = json.loads(out.stdout)["sim"]
    assert sim["scenario"] == "trot-walk" and not sim["metrics_first_run"]["fell"]
    assert sim["plant_step_cpu_median_ms"] > 0
    # The stack's step includes the plant's (the speed itself is benchmarked, not tested).
    assert sim["stack_over_plant_step"] > 1.0
    breakdown = sim["breakdown_ms_per_sim_s"]
    assert "RfMpc.solve (MPC core)" in breakdown
    assert breakdown["RfMpc.solve (MPC core)"]["calls_per_sim_s"] == pytest.approx(250.0)
