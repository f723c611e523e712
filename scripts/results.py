"""Regenerate the results pages of the documentation: every figure and table by one command.

    .venv/bin/python scripts/results.py --all                 # everything (long: tens of minutes)
    .venv/bin/python scripts/results.py benchmark stability   # some
    .venv/bin/python scripts/results.py --list                # the names and their commands

Each result is one command (``pvf ...`` or ``scripts/...``). This script runs it and writes
``docs/results/_fragments/<name>.md``: a line naming the command, the commit and the machine
(cores, load average when it started), then the command's table (its stdout, or a Markdown
file it wrote) and copies of the figures it wrote into ``docs/img/results/``. The results
pages include those fragments, so a page shows exactly what its command last printed. The
``benchmark`` result also rewrites the table of the README between its two markers.

Benchmark workers pin BLAS and torch to one thread (the environment below), so the figures
measure the simulation, not thread contention. A command that fails leaves the previous
fragment in place and stops the script with its exit status.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pvf_gym import assist

ROOT = Path(__file__).resolve().parent.parent
FRAGMENTS = ROOT / "docs" / "results" / "_fragments"
IMAGES = ROOT / "docs" / "img" / "results"
RUNS = ROOT / "runs" / "results"
README = ROOT / "README.md"
README_BEGIN = "<!-- results:benchmark begin (scripts/results.py writes this table) -->"
README_END = "<!-- results:benchmark end -->"
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "2", "MUJOCO_GL": "egl"}


@dataclass(frozen=True)
class Result:
    """One command of a results page and what of its output the page shows.

    Attributes:
        name: the fragment's name, ``docs/results/_fragments/<name>.md``.
        command: argv as a user types it from the repository root (``pvf`` and ``python``
            are run from the current virtual environment).
        table: a Markdown file the command writes, shown instead of its stdout.
        figures: (file the command writes, name under ``docs/img/results/``) pairs.
    """

    name: str
    command: tuple[str, ...]
    table: str | None = None
    figures: tuple[tuple[str, str], ...] = field(default_factory=tuple)


def _runs(name: str) -> str:
    return str((RUNS / name).relative_to(ROOT))


PEOPLE_SCENES = ("pvf_gym/Cupboard-v0", "pvf_gym/CupboardThree-v0", "pvf_gym/CupboardArm6-v0",
                 "pvf_gym/Fork-v0")  # fmt: skip
"""The registered scenes the people's leaderboard ranks the methods on."""


PUSH = ("blend?inference=push", "blend?inference=push&arbitration=aggressive")
"""``blend`` reading the operator's push instead of the wrist's path, timid and aggressive."""


def _scene_folder(env_id: str) -> str:
    """A scene's run folder under a several-scene ``--out`` (``pvf_gym.benchmark.design.scene_folders``)."""
    from pvf_gym.benchmark.design import scene_folders

    return scene_folders(Path("."), PEOPLE_SCENES)[env_id].name


RESULTS: tuple[Result, ...] = (
    Result("benchmark", ("pvf", "benchmark", "--out", _runs("benchmark"), "--no-progress"),
           table=f"{_runs('benchmark')}/table.md",
           figures=((f"{_runs('benchmark')}/figure.png", "benchmark.png"),)),
    Result("operators_eval", ("pvf", "operators", "eval", "--episodes", "10")),
    Result("scene_arm6", ("pvf", "benchmark", "--operators", "population",
                          "--env-kwarg", "xml_file=assets/arm6_cupboard.xml",
                          "--env-kwarg", "guides=assets/arm6_cupboard_guides.npz",
                          "--out", _runs("scene_arm6"), "--no-progress"),
           table=f"{_runs('scene_arm6')}/table.md"),
    Result("scene_three_shelves", ("pvf", "benchmark", "--operators", "population",
                                   "--env-kwarg", "xml_file=assets/cupboard_three_shelves.xml",
                                   "--env-kwarg", "guides=assets/three_shelves_guides.npz",
                                   "--out", _runs("scene_three_shelves"), "--no-progress"),
           table=f"{_runs('scene_three_shelves')}/table.md"),
    Result("leaderboard", ("pvf", "benchmark", "--methods", ",".join((*assist.builtins(), *PUSH)),
                           *(flag for e in PEOPLE_SCENES for flag in ("--env-id", e)),
                           "--episodes", "5", "--workers", "2", "--out", _runs("leaderboard"),
                           "--no-progress"),
           table=f"{_runs('leaderboard')}/leaderboard.md",
           figures=tuple((f"{_runs('leaderboard')}/{_scene_folder(e)}/pareto.png",
                          f"pareto_{_scene_folder(e)}.png") for e in PEOPLE_SCENES)),
    Result("leaderboard_straight", ("pvf", "benchmark", "--env-id", "pvf_gym/Fork-v0",
                                    "--operators",
                                    "straight=agents:StraightPushOperator?force_limit=20",
                                    "--methods", ",".join((*assist.builtins(), *PUSH)),
                                    "--episodes", "3",
                                    "--workers", "2", "--out", _runs("leaderboard_straight"),
                                    "--no-progress"),
           table=f"{_runs('leaderboard_straight')}/leaderboard.md",
           figures=((f"{_runs('leaderboard_straight')}/pareto.png", "pareto_straight_fork.png"),)),
    Result("straight_diagnosis", ("python", "scripts/diagnose_straight_push.py")),
    Result("trained_training", ("python", "scripts/training_records.py")),
    Result("trained_eval", ("python", "scripts/eval_trained.py", "--operators",
                            "ppo,sac,ppo_naive,sac_naive", "--episodes", "10",
                            "--scene-episodes", "3", "--users", "4", "--people-episodes", "3",
                            "--workers", "2", "--out", _runs("trained_eval"))),
    Result("people_predictions", ("python", "scripts/calibrate_population.py", "--predict-only",
                                  "--users", "10", "--episodes", "2", "--workers", "2")),
    Result("people_refit", ("python", "scripts/calibrate_population.py", "--users", "10",
                            "--episodes", "2", "--budget", "30", "--workers", "2",
                            "--out", f"{_runs('calibration')}/refit.json")),
    Result("people_guides", ("python", "scripts/make_scene_guides.py", "cupboard", "fork")),
    Result("people_demonstrators", ("python", "scripts/compare_demonstrators.py")),
    Result("people_diagnosis", ("python", "scripts/diagnose_capture.py", "--users", "8",
                                "--episodes", "5", "--workers", "2")),
    Result("reliance_sweep", ("python", "scripts/sweep_reliance.py", "--reliance", "0,0.5,1",
                              "--users", "4", "--episodes", "2", "--workers", "2")),
    Result("guides_learn", ("pvf", "guides", "learn", "assets/cupboard_demos.npz", "--by-task",
                            "--out", f"{_runs('guides')}/cupboard_guides.npz",
                            "--figure", f"{_runs('guides')}/guides_learned.png"),
           figures=((f"{_runs('guides')}/guides_learned.png", "guides_learned.png"),)),
    Result("guides_grown", ("python", "scripts/compare_grown_library.py")),
    Result("passivity_none", ("python", "scripts/check_passivity.py")),
    Result("passivity_multi", ("python", "scripts/check_passivity.py", "--assistance", "multi")),
    Result("passivity_tank", ("python", "scripts/check_passivity.py", "--assistance", "multi",
                              "--energy-tank")),
    Result("stability", ("pvf", "stability", "--trials", "200", "--out", _runs("stability")),
           figures=((f"{_runs('stability')}/basin.png", "stability_basin.png"),
                    (f"{_runs('stability')}/lyapunov.png", "stability_lyapunov.png"))),
    Result("stability_tank", ("pvf", "stability", "--trials", "200", "--energy-tank",
                              "--out", _runs("stability_tank"))),
    Result("stability_learned", ("pvf", "stability", "--trials", "200", "--method", "learned",
                                 "--energy-tank", "--out", _runs("stability_learned"))),
    Result("learned_curve", ("python", "scripts/learned_curve.py", "--out", _runs("learned_curve")),
           figures=((f"{_runs('learned_curve')}/curve.png", "learned_curve.png"),)),
    Result("learned_heldout", ("pvf", "benchmark", "--env-id", "pvf_gym/Shelves-v0",
                               "--scene-seeds", "0-19", "--methods", "paper,escape,learned",
                               "--episodes", "3", "--workers", "2", "--out",
                               _runs("learned_heldout"), "--no-progress"),
           table=f"{_runs('learned_heldout')}/family.md"),
    Result("bench_env", ("python", "scripts/bench_env.py")),
    Result("bench_guides", ("python", "scripts/bench_guides.py")),
    Result("bench_render", ("python", "scripts/bench_render.py", "--rounds", "9", "--frames", "10")),
    Result("bench_vector", ("python", "scripts/bench_vector.py")),
    Result("bench_methods", ("python", "scripts/bench_methods.py")),
    Result("bench_scale", ("python", "scripts/bench_scale.py", "--users", "20", "--episodes", "20")),
    Result("bench_benchmark", ("python", "scripts/bench_benchmark.py", "--study", "--backends",
                                 "local")),
    Result("bench_study_1e5", ("python", "scripts/bench_benchmark.py", "--study", "--episodes",
                               "100000", "--repeats", "1", "--backends", "local")),
    Result("bench_study", ("python", "scripts/bench_benchmark.py", "--study", "--repeats", "1")),
)
BY_NAME = {r.name: r for r in RESULTS}


def _argv(command: Sequence[str]) -> list[str]:
    """The command with ``pvf`` and ``python`` taken from this interpreter's environment."""
    bin_dir = Path(sys.executable).parent
    head = {"pvf": str(bin_dir / "pvf"), "python": sys.executable}.get(command[0], command[0])
    return [head, *command[1:]]


def _commit() -> str:
    """The short hash of HEAD, with ``+changes`` when the measured code differs from it."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                          capture_output=True, check=True).stdout.strip()
    # Only what the commands run counts: the docs, the tests and this script's own output
    # do not change a measured figure.
    measured = ["pvf_gym", "agents", "assets", "scripts", ":!scripts/results.py",
                "pyproject.toml", "constraints.txt"]
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                            *measured], cwd=ROOT, text=True, capture_output=True,
                           check=True).stdout.strip()
    return f"{head}+changes" if dirty else head


def machine() -> str:
    """Cores and the 1-minute load average now, as the pages state them."""
    return f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"


def fragment(result: Result, commit: str, where: str, stdout: str) -> str:
    """The Markdown a results page includes for ``result``."""
    lines = [
        f"Written by `{shlex.join(result.command)}` at commit `{commit}` on {where}.",
        "",
    ]
    for _, image in result.figures:
        lines += [f"![{result.name}: {image}](/img/results/{image})", ""]
    if result.table is not None:
        table = (ROOT / result.table).read_text(encoding="utf-8").strip()
        lines += [demote_headings(table), ""]
    else:
        lines += ["```text", stdout.rstrip(), "```", ""]
    return "\n".join(lines)


def demote_headings(markdown: str) -> str:
    """Every Markdown heading one level down, so a report sits under its page's title."""
    return re.sub(r"^(#{1,5}) ", r"#\1 ", markdown, flags=re.MULTILINE)


def first_table(markdown: str) -> str:
    """The first Markdown table of ``markdown`` (its contiguous ``|`` lines)."""
    lines = markdown.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return "\n".join(lines[start:end])


def replace_between(text: str, begin: str, end: str, body: str) -> str:
    """``text`` with everything between the ``begin`` and ``end`` lines replaced by ``body``."""
    try:
        head, rest = text.split(begin + "\n", 1)
        _, tail = rest.split(end, 1)
    except ValueError:
        raise ValueError(f"markers {begin!r} and {end!r} not both found") from None
    return f"{head}{begin}\n{body.strip()}\n{end}{tail}"


def clear_output(command: Sequence[str]) -> None:
    """Remove the folder a command's ``--out`` names under ``runs/results/``, if any.

    ``pvf benchmark`` resumes a folder whose design matches, so a rerun after a change to
    the people or the env would otherwise report the episodes of the last run, not new ones.
    """
    args = list(command)
    if "--out" not in args or args.index("--out") + 1 >= len(args):
        return
    out = (ROOT / args[args.index("--out") + 1]).resolve()
    if out.is_relative_to(RUNS.resolve()) and out.is_dir():
        shutil.rmtree(out)


def run(result: Result, fragments: Path = FRAGMENTS, images: Path = IMAGES) -> Path:
    """Run one result's command and write its fragment (and figures); returns the fragment."""
    where, commit = machine(), _commit()
    print(f"$ {shlex.join(result.command)}    [{where}]", flush=True)
    clear_output(result.command)
    env = {**os.environ, **ONE_THREAD}
    done = subprocess.run(_argv(result.command), cwd=ROOT, env=env, text=True,
                          stdout=subprocess.PIPE)
    sys.stdout.write(done.stdout)
    # The pages say where a figure was made by cores and load only, not by folder.
    stdout = done.stdout.replace(f"{ROOT}/", "")
    if done.returncode != 0:
        raise SystemExit(f"{result.name}: the command failed with exit status {done.returncode}")
    images.mkdir(parents=True, exist_ok=True)
    for source, image in result.figures:
        shutil.copyfile(ROOT / source, images / image)
    fragments.mkdir(parents=True, exist_ok=True)
    path = fragments / f"{result.name}.md"
    path.write_text(fragment(result, commit, where, stdout), encoding="utf-8")
    if result.name == "benchmark" and README.exists() and result.table is not None:
        table = first_table((ROOT / result.table).read_text(encoding="utf-8"))
        README.write_text(replace_between(README.read_text(encoding="utf-8"), README_BEGIN,
                                          README_END, table), encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help="results to regenerate")
    parser.add_argument("--all", action="store_true", help="every result, in page order")
    parser.add_argument("--list", action="store_true", help="print the names and commands")
    args = parser.parse_args(argv)
    if args.list:
        for r in RESULTS:
            print(f"{r.name:<22}{shlex.join(r.command)}")
        return 0
    unknown = [n for n in args.names if n not in BY_NAME]
    if unknown or not (args.names or args.all):
        valid = ", ".join(BY_NAME)
        parser.error(f"unknown result(s) {', '.join(unknown)}; valid: {valid}" if unknown
                     else f"name results to regenerate, or --all; valid: {valid}")
    for result in RESULTS if args.all else [BY_NAME[n] for n in args.names]:
        run(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
