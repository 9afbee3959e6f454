"""Every runnable diagrams/ script's --help: it exits 0 without planning or
simulating, its description's first paragraph says what the script
prints and writes, every option has a help text stating its default (or
is a flag), and a number option refuses NaN (and a negative value where
it is a duration, a count or a limit) with argparse's one-line error
naming the flag, exit 2."""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DIAGRAMS = ROOT / "diagrams"
SCRIPTS = sorted(p.name for p in DIAGRAMS.glob("*.py")
                 if not p.name.startswith("_"))
#: Owned by another change: its --from-json states no default and its
#: --floor-friction takes NaN; checked for exit 0 only until that lands.
NOT_YET_CHECKED = set()
CHECKED = [s for s in SCRIPTS if s not in NOT_YET_CHECKED]

#: Options that must refuse a negative value (durations, counts, limits).
NEGATIVE_REFUSED = [
    ("analysis.py", "--torque-limit"), ("analysis.py", "--grid"),
    ("arc.py", "--speed"), ("arc.py", "--max-lean-deg"),
    ("arc_corridor.py", "--half-width"),
    ("arc_corridor.py", "--max-lean-deg"),
    ("balance.py", "--push-seconds"), ("balance.py", "--torque-limit"),
    ("draw_diagram.py", "--max-depth"), ("hallway.py", "--workers"),
    ("hallway.py", "--overlap"), ("hallway.py", "--lean-deg"),
    ("navigate.py", "--max-lean-deg"), ("plant_fall.py", "--t-final"),
]


def _env():
    env = dict(os.environ, COLUMNS="80")
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    return env


def _run(*argv):
    return subprocess.Popen([sys.executable, *argv], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


#: Runs each script as `python diagrams/<script> --help` would, one after
#: the other in one child process (the imports shared, not paid once per
#: script), and prints {script: [exit code, stdout, stderr]} as JSON.
CHILD = r"""
import contextlib, io, json, runpy, sys, traceback
diagrams, scripts = sys.argv[1], sys.argv[2:]
sys.path.insert(0, diagrams)
out = {}
for script in scripts:
    stdout, stderr, code = io.StringIO(), io.StringIO(), None
    sys.argv = [script, "--help"]
    with contextlib.redirect_stdout(stdout), \
            contextlib.redirect_stderr(stderr):
        try:
            runpy.run_path(f"{diagrams}/{script}", run_name="__main__")
        except SystemExit as e:
            code = e.code
        except BaseException:
            code = "raised"
            traceback.print_exc()
    out[script] = [code, stdout.getvalue(), stderr.getvalue()]
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def helps():
    """{script: (exit code, stdout, stderr)} of every script's --help."""
    process = _run("-c", CHILD, str(DIAGRAMS), *SCRIPTS)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    return {k: tuple(v) for k, v in json.loads(stdout).items()}


def options(help_text):
    """[(invocation, its help text)] of the options section."""
    section = help_text.split("\noptions:\n", 1)[1]
    entries = []
    for line in section.splitlines():
        if re.match(r"  -", line):
            invocation, _, text = line.strip().partition("  ")
            entries.append([invocation, text.strip()])
        elif line.startswith("   ") and entries:
            entries[-1][1] = f"{entries[-1][1]} {line.strip()}".strip()
    return [tuple(e) for e in entries]


def takes_value(invocation):
    return not invocation.split()[-1].startswith("-")


def test_the_option_parser_reads_argparse_layout():
    text = ("usage: x\n\nWhat.\n\noptions:\n  -h, --help  show this\n"
            "  --json      a flag\n  --speed-of-the-ball M_S\n"
            "              speed, m/s (default:\n              0.1)\n")
    assert options(text) == [
        ("-h, --help", "show this"), ("--json", "a flag"),
        ("--speed-of-the-ball M_S", "speed, m/s (default: 0.1)")]
    assert [takes_value(i) for i, _ in options(text)] == [False, False,
                                                          True]


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_exits_zero_at_once(helps, script):
    code, stdout, stderr = helps[script]
    assert code == 0, stderr
    assert stdout.startswith(f"usage: {script}"), stdout[:200]
    assert "Traceback" not in stderr


@pytest.mark.parametrize("script", CHECKED)
def test_description_says_what_it_prints_and_writes(helps, script):
    stdout = helps[script][1]
    description = stdout.split("\n\n", 1)[1].split("\noptions:\n")[0]
    first = description.split("\n\n")[0].lower()
    assert "print" in first and "writ" in first, first


@pytest.mark.parametrize("script", CHECKED)
def test_every_option_states_its_default_or_is_a_flag(helps, script):
    entries = options(helps[script][1])
    assert entries[0][0] == "-h, --help"
    for invocation, text in entries:
        assert text, f"{script} {invocation}: no help text"
        if takes_value(invocation):
            assert "default" in text, f"{script} {invocation}: {text}"


@pytest.fixture(scope="module")
def parsers():
    """{script: its build_parser()}, the scripts imported (diagrams/ on
    the path, as when run)."""
    out = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(DIAGRAMS))
        for script in CHECKED:
            spec = importlib.util.spec_from_file_location(
                f"diagram_script_{Path(script).stem}", DIAGRAMS / script)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            out[script] = module.build_parser()
    return out


def _error_line(capsys, flag):
    """argparse's error just printed: one line naming the flag."""
    errors = [line for line in capsys.readouterr().err.splitlines()
              if "error:" in line]
    assert len(errors) == 1 and f"argument {flag}:" in errors[0], errors
    return errors[0]


def _refused(parser, flag, value, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args([flag, value])
    assert exit_info.value.code == 2
    return _error_line(capsys, flag)


@pytest.mark.parametrize("script", CHECKED)
def test_number_options_refuse_nan(helps, parsers, script, capsys):
    """Every option that takes a value either keeps it as text (a path)
    or refuses NaN and infinity."""
    parser = parsers[script]
    for invocation, _ in options(helps[script][1]):
        if not takes_value(invocation):
            continue
        flag = invocation.split()[0]
        dest = flag.lstrip("-").replace("-", "_")
        for bad in ("nan", "inf"):
            try:
                args = parser.parse_args([flag, bad])
            except SystemExit as e:
                assert e.code == 2
                _error_line(capsys, flag)
            else:
                assert isinstance(vars(args)[dest], (str, Path)), \
                    f"{script} {flag} took {bad!r}"


@pytest.mark.parametrize("script, flag", NEGATIVE_REFUSED)
def test_negative_values_are_refused(parsers, script, flag, capsys):
    message = _refused(parsers[script], flag, "-1", capsys)
    assert "'-1'" in message


def test_the_command_line_error_is_one_line_without_traceback():
    process = _run(str(DIAGRAMS / "plant_fall.py"), "--t-final", "-1.5")
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 2
    assert stdout == "" and "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == (
        "plant_fall.py: error: argument --t-final: must be > 0, got "
        "'-1.5'")
