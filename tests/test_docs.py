"""The documentation is checked like code: it builds strictly, its commands parse, its
tutorials run, and the environment's specification matches the class it describes.

* the Sphinx site builds with warnings as errors (``-W``, nitpicky API pages) and holds
  the pages written from the code (the env spec, the CLI reference, the API);
* every ``pvf`` command in a code block of ``docs/`` or the README is accepted by the
  ``pvf`` argparse parsers (parsed, not run);
* the env's class docstring lists exactly the constructor's keyword arguments with their
  defaults, and names every ``info`` key the env returns;
* the three tutorials run and do what their pages say.
"""

from __future__ import annotations

import ast
import contextlib
import csv
import inspect
import io
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym  # noqa: F401
from pvf_gym.cli import build_parser
from pvf_gym.envs.cupboard import CupboardEnv

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
TUTORIALS = DOCS / "tutorials"
GENERATED = ("_build", "_generated", "generated", "pilot")
SHELL_LANGS = {"bash", "sh", "shell", "console"}
ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def doc_files() -> list[Path]:
    """The hand-written Markdown pages of the site, and the README."""
    pages = [p for p in DOCS.rglob("*.md") if not set(p.relative_to(DOCS).parts) & set(GENERATED)]
    return sorted(pages) + [ROOT / "README.md"]


def shell_lines(text: str) -> list[tuple[int, str]]:
    """(line number, command) of every line in the shell code blocks of a Markdown text.

    Lines ending in a backslash are joined with the next, and a leading ``$ `` prompt is
    dropped, so each entry is one command as a user would type it.
    """
    found: list[tuple[int, str]] = []
    fence: str | None = None
    pending, start = "", 0
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if fence is None:
            match = re.match(r"^(```+|~~~+)\s*\{?([\w-]*)\}?", stripped)
            if match:
                fence = (
                    match.group(1) if match.group(2) in SHELL_LANGS else "skip:" + match.group(1)
                )
            continue
        if stripped.startswith(fence.removeprefix("skip:")) and not stripped.strip("`~"):
            fence = None
            continue
        if fence.startswith("skip:"):
            continue
        if not pending:
            start = number
        pending += stripped.removeprefix("$ ")
        if pending.endswith("\\"):
            pending = pending[:-1] + " "
            continue
        found.append((start, pending))
        pending = ""
    return found


def pvf_argv(command: str) -> list[str] | None:
    """The arguments after ``pvf`` (or ``.venv/bin/pvf``), or None for another program."""
    words = shlex.split(command, comments=True)
    if not words or words[0] not in ("pvf", ".venv/bin/pvf"):
        return None
    return words[1:]


def parse_error(argv: list[str]) -> str | None:
    """argparse's complaint about ``pvf ARGV``, or None when the parsers accept it."""
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            build_parser().parse_args(argv)
    except SystemExit as exc:
        if exc.code not in (0, None):
            return stderr.getvalue().strip().splitlines()[-1]
    return None


def documented_commands() -> list[tuple[str, list[str]]]:
    """(where, argv) for every ``pvf`` command in a shell block of the docs or README."""
    found = []
    for path in doc_files():
        for number, line in shell_lines(path.read_text(encoding="utf-8")):
            argv = pvf_argv(line)
            if argv is not None:
                found.append((f"{path.relative_to(ROOT)}:{number}", argv))
    return found


def test_every_pvf_command_in_the_docs_parses() -> None:
    commands = documented_commands()
    # The pages hold dozens of commands; finding few means the block parser broke.
    assert len(commands) >= 30, commands
    assert {argv[0] for _, argv in commands} >= {
        "benchmark",
        "guides",
        "play",
        "compare",
        "sweep",
        "train",
        "stability",
        "operators",
    }
    bad = [
        f"{where}: pvf {shlex.join(argv)}: {error}"
        for where, argv in commands
        if (error := parse_error(argv)) is not None
    ]
    assert not bad, "\n".join(bad)


def test_the_command_check_catches_wrong_flags_and_commands() -> None:
    text = "```bash\npvf benchmark --episodes 2 \\\n    --no-such-flag\npvf bencmark\n```\n"
    lines = shell_lines(text)
    assert lines == [(2, "pvf benchmark --episodes 2  --no-such-flag"), (4, "pvf bencmark")]
    errors = [parse_error(pvf_argv(line) or []) for _, line in lines]
    assert "--no-such-flag" in (errors[0] or "")
    assert "bencmark" in (errors[1] or "")
    assert parse_error(["benchmark", "--episodes", "2"]) is None
    assert pvf_argv("python scripts/bench_env.py") is None


def _section(doc: str, title: str) -> str:
    """The text of the docstring's ``## title`` section."""
    return doc.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]


def documented_kwargs() -> dict[str, object]:
    """Keyword → default from the Arguments table of ``CupboardEnv``'s docstring."""
    table: dict[str, object] = {}
    for row in _section(inspect.getdoc(CupboardEnv) or "", "Arguments").splitlines():
        if not row.startswith("| `"):
            continue
        names_cell, defaults_cell = (c.strip() for c in row.strip("|").split("|")[:2])
        names = re.findall(r"`(\w+)`", names_cell)
        defaults = [ast.literal_eval(v.strip().strip("`")) for v in defaults_cell.split(",")]
        assert len(names) == len(defaults), row
        table.update(zip(names, defaults, strict=True))
    return table


def test_env_docstring_lists_every_kwarg_with_its_default() -> None:
    signature = inspect.signature(CupboardEnv).parameters
    documented = documented_kwargs()
    assert set(documented) == set(signature), (
        f"in the docstring only: {sorted(set(documented) - set(signature))}; "
        f"in the signature only: {sorted(set(signature) - set(documented))}"
    )
    wrong = {
        n: (d, signature[n].default) for n, d in documented.items() if d != signature[n].default
    }
    assert not wrong, f"docstring default vs signature default: {wrong}"


def test_env_docstring_names_every_info_key() -> None:
    doc = inspect.getdoc(CupboardEnv) or ""
    named = set(re.findall(r"`(\w+)`", _section(doc, "Info") + _section(doc, "Rewards")))
    env = gym.make("pvf_gym/Cupboard-v0")
    _, info = env.reset(seed=0)
    keys = set(info)
    keys |= set(env.step(np.zeros(3, dtype=np.float32))[4])
    env.close()
    assert keys - named == set(), f"info keys missing from the docstring: {sorted(keys - named)}"


def test_site_builds_without_warnings(tmp_path: Path) -> None:
    pytest.importorskip("sphinx", reason="the docs extra is not installed")
    out = tmp_path / "html"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "-d",
            str(tmp_path / "doctrees"),
            str(DOCS),
            str(out),
        ],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-5000:]
    spec = (out / "environment.html").read_text(encoding="utf-8")
    for kwarg in inspect.signature(CupboardEnv).parameters:
        assert kwarg in spec, f"the environment page lacks {kwarg!r}"
    cli = (out / "cli.html").read_text(encoding="utf-8")
    for command in (
        "benchmark",
        "compare",
        "demo",
        "demos record",
        "guides learn",
        "guides add",
        "guides import",
        "guides ends",
        "guides check",
        "operators eval",
        "play",
        "scene new",
        "stability",
        "sweep",
        "train",
    ):
        assert f"pvf {command}" in cli, command
    api = (out / "api" / "generated" / "pvf_gym.envs.html").read_text(encoding="utf-8")
    assert 'id="pvf_gym.envs.cupboard.CupboardEnv"' in api
    assert 'id="pvf_gym.benchmark.operator.Operator"' in (
        out / "api" / "generated" / "pvf_gym.benchmark.html"
    ).read_text(encoding="utf-8")
    # Offline: no page loads a script or a stylesheet from the network, the maths included.
    remote = re.compile(r"<(?:script|link)\b[^>]*\b(?:src|href)=[\"']?(?:https?:)?//", re.I)
    pages = sorted(out.rglob("*.html"))
    assert len(pages) > 20
    for page in pages:
        html = page.read_text(encoding="utf-8")
        found = remote.search(html)
        assert found is None, f"{page.relative_to(out)} loads {found.group(0)}..."
        assert "ndarray[tuple" not in html and "TypeAliasForwardRef" not in html, page
    controller = (out / "controller.html").read_text(encoding="utf-8")
    assert 'src="_static/mathjax/tex-chtml.js"' in controller
    assert (out / "_static" / "mathjax" / "tex-chtml.js").is_file()


def _run(argv: list[str], cwd: Path) -> str:
    done = subprocess.run(argv, cwd=cwd, env=ENV, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-5000:]
    return done.stdout


def test_own_operator_tutorial_runs_and_the_guides_carry_it(tmp_path: Path) -> None:
    out = _run([sys.executable, "my_operator.py"], TUTORIALS)
    rows = [line.split() for line in out.splitlines()[1:] if line.strip()]
    assert [(r[0], r[1]) for r in rows] == [
        (m, t) for m in ("none", "single", "multi") for t in ("upper", "lower")
    ]
    guided = [r for r in rows if r[0] != "none"]
    assert all(r[2] == "True" and r[5] == "0" for r in guided), out
    # the page's word: pushing straight at the goal runs into the cupboard without guides
    assert all(r[2] == "False" and int(r[5]) > 0 for r in rows if r[0] == "none"), out
    # The page's benchmark command, with a smaller design.
    _run(
        [
            str(Path(sys.executable).with_name("pvf")),
            "benchmark",
            "--operators",
            "spring=my_operator:make?stiffness=300",
            "--episodes",
            "1",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path / "spring"),
        ],
        TUTORIALS,
    )
    with open(tmp_path / "spring" / "episodes.csv", newline="") as f:
        episodes = list(csv.DictReader(f))
    assert len(episodes) == 6
    assert {e["user"] for e in episodes} == {"spring"}


def test_own_batch_operator_acts_as_the_spring_and_its_bytes_do_not_depend_on_the_batch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The page's SpringHands: each row is SpringHand's action; --batch 1 and 4 same bytes."""
    monkeypatch.syspath_prepend(str(TUTORIALS))
    import my_operator

    rng = np.random.default_rng(3)
    obs = rng.normal(0.0, 0.5, (5, 15)).astype(np.float32)
    seeds = [11, 12, 13, 14, 15]
    hands = my_operator.make_batch(noise=2.0)
    hands.reset_batch(seeds, np.ones(5, dtype=bool))
    ones = [my_operator.make(noise=2.0) for _ in seeds]
    for one, seed in zip(ones, seeds, strict=True):
        one.reset(seed)
    for _ in range(3):
        got = hands.act_batch(obs, {})
        want = np.stack([one(o, {}) for one, o in zip(ones, obs, strict=True)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    assert float(np.abs(want).max()) > 0.1  # the spring pushes, and the limit bites
    pvf = str(Path(sys.executable).with_name("pvf"))
    rows = []
    for batch in ("1", "4"):
        out = tmp_path / f"b{batch}"
        _run([pvf, "benchmark", "--operators", "springs=my_operator:make_batch", "--episodes",
              "2", "--workers", "1", "--batch", batch, "--no-progress", "--out", str(out)],
             TUTORIALS)  # fmt: skip
        rows.append((out / "episodes.csv").read_bytes())
    assert rows[0] == rows[1] and rows[0].count(b"\n") == 13


def test_own_task_tutorial_learns_the_task_and_benchmarks_it(tmp_path: Path) -> None:
    out = _run([sys.executable, "own_task.py", "--out", str(tmp_path)], TUTORIALS)
    assert "tasks: ('upper', 'lower', 'lift')" in out
    from pvf_gym.guides import load_guides

    assert list(load_guides(tmp_path / "mylib.npz").names) == ["upper", "lower", "lift"]
    with open(tmp_path / "bench" / "episodes.csv", newline="") as f:
        episodes = list(csv.DictReader(f))
    assert sorted(e["mode"] for e in episodes) == ["multi", "none", "single"]
    assert {e["task"] for e in episodes} == {"lift"}


def test_training_tutorial_trains_and_loads_the_model(tmp_path: Path) -> None:
    out = _run(
        [sys.executable, "train_operator.py", "--out", str(tmp_path), "--timesteps", "1024"],
        TUTORIALS,
    )
    assert (tmp_path / "ppo_smoke" / "model.zip").is_file()
    assert "one episode in 'multi': success" in out
