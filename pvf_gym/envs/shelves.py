"""``pvf_gym/Shelves-v0``: the env of a generated scene, cached on disk by its seed.

``gym.make("pvf_gym/Shelves-v0", scene_seed=k, n_goals=n)`` is the cupboard env
(:class:`~pvf_gym.envs.cupboard.CupboardEnv`, every other keyword as there) on the scene
that seed draws (:mod:`pvf_gym.scene.family`), with guides learned from demonstrations of
that scene. The first make of a seed generates its folder,
``<cache>/shelves/<scene_seed>-<n_goals>/``; every later one reads it:

* ``scene.xml``: :func:`pvf_gym.scene.family.draw_scene`;
* ``demos.npz``, ``guides.npz``: from the **guide maker**, see below;
* ``layout.json``: what the seed drew, the maker and the format version (written last).

**Why a guide maker is looked up, not imported.** The demonstrators are people of the
person model, which lives in ``agents``; ``pvf_gym`` never imports ``agents`` (DESIGN.md's
layers). So ``pvf_gym`` owns the scene, the cache and the contract of a maker
(:class:`GuideMaker`: the scene file and a folder in, ``demos.npz`` and ``guides.npz`` written
there), and finds the maker through the entry-point group :data:`ENTRY_POINT_GROUP` of the
installed distributions, as it finds assistance plug-ins. The project's own distribution
names ``agents.shelves:people_guides`` there (``pyproject.toml``): people demonstrate in
"none" and the project's learner learns one guide per task. The import runs at generation
only, so an env read from the cache needs no ``agents`` at all.

**The cache** is ``$PVF_GYM_CACHE`` if set, else ``$XDG_CACHE_HOME/pvf_gym`` (``~/.cache/pvf_gym``
without it). A folder is generated in a temporary folder beside its final place and renamed
onto it when complete (one ``os.rename``, atomic on a file system), so a run killed midway
leaves no half-written scene, only a ``.tmp`` folder that the next generation of that seed
removes. A folder of another :data:`CACHE_FORMAT` is generated anew.

The same seed gives the same bytes: the scene from the seed's stream, the demos from the
demonstrators' seed, the guides from a fixed learner seed, every ``.npz`` written without
time stamps (:func:`pvf_gym.files.savez_reproducible`).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from pvf_gym.files import _umask, write_json_atomic
from pvf_gym.scene.family import check_family_args, draw_scene

ENTRY_POINT_GROUP = "pvf_gym.scene_guides"
"""Entry-point group of guide makers; the first name in sorted order is used."""
CACHE_ENV = "PVF_GYM_CACHE"
"""Environment variable naming the cache folder (default: the user's cache folder)."""
CACHE_FORMAT = 3
"""Version of a cached scene folder's layout and of how its demos and guides are made; a
folder of another version is regenerated. 2: the demonstrators feed the load's inertia
forward (``agents.person``'s ``internal_model``). 3: a guide's number of components is
chosen by held-out likelihood (:func:`pvf_gym.guides.fitting.choose_k`)."""
DEFAULT_SCENE_SEED = 0
DEFAULT_N_GOALS = 3
"""Defaults of ``scene_seed`` and ``n_goals``: a family's first scene, three goals."""
DEMOS_PER_TASK = 8
"""Demonstrations per task the shipped maker records (the fork's own count)."""
FAMILY_KWARGS = ("scene_seed", "n_goals")
"""The keywords a family env takes beyond :class:`~pvf_gym.envs.cupboard.CupboardEnv`'s."""
OWN_KWARGS = ("xml_file", "guides")
"""CupboardEnv keywords a family env sets itself from the seed."""
FILES = ("scene.xml", "demos.npz", "guides.npz", "layout.json")


class GuideMaker(Protocol):
    """Writes ``demos.npz`` and ``guides.npz`` for the scene ``xml_file`` into ``folder``.

    ``demos_per_task`` demonstrations of each of the scene's tasks; the result must depend
    on nothing but the scene file and ``demos_per_task`` (the cache's bytes promise).
    Returns a JSON-ready record of what it did (who demonstrated, how many demos). A scene
    its demonstrators cannot show cleanly is rejected with a
    :class:`~pvf_gym.scene.generate.SceneError`: the seed then draws its next layout.
    """

    def __call__(self, xml_file: Path, folder: Path, demos_per_task: int) -> dict[str, Any]: ...


@dataclass(frozen=True)
class SceneFiles:
    """A generated scene's cached files and whether this call generated them."""

    folder: Path
    generated: bool

    @property
    def xml_file(self) -> Path:
        return self.folder / "scene.xml"

    @property
    def guides(self) -> Path:
        return self.folder / "guides.npz"

    @property
    def demos(self) -> Path:
        return self.folder / "demos.npz"

    def layout(self) -> dict[str, Any]:
        """The folder's ``layout.json``."""
        return dict(json.loads((self.folder / "layout.json").read_text(encoding="utf-8")))


def cache_root() -> Path:
    """``$PVF_GYM_CACHE``, else ``$XDG_CACHE_HOME/pvf_gym``, else ``~/.cache/pvf_gym``."""
    named = os.environ.get(CACHE_ENV)
    if named:
        return Path(named).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base) / "pvf_gym"


def guide_maker() -> tuple[str, GuideMaker]:
    """The installed guide maker (:data:`ENTRY_POINT_GROUP`): ``(entry point, maker)``."""
    found = sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
    if not found:
        raise RuntimeError(
            f"no guide maker is installed in the entry-point group {ENTRY_POINT_GROUP!r}; "
            "reinstall pvf_gym (pip install -e .), whose distribution names "
            "agents.shelves:people_guides there"
        )
    return found[0].value, found[0].load()


def _complete(folder: Path, demos_per_task: int) -> bool:
    """Whether ``folder`` holds a whole scene of this format and demo count."""
    try:
        layout = json.loads((folder / "layout.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (
        isinstance(layout, dict)
        and layout.get("format_version") == CACHE_FORMAT
        and layout.get("demos_per_task") == demos_per_task
        and all((folder / name).is_file() for name in FILES)
    )


def scene_folder(
    scene_seed: int, n_goals: int, demos_per_task: int = DEMOS_PER_TASK, root: Path | None = None
) -> Path:
    """Where a scene is cached: ``<root>/shelves/<seed>-<n>`` (``-d<k>`` for another demo count)."""
    suffix = "" if demos_per_task == DEMOS_PER_TASK else f"-d{demos_per_task}"
    return (cache_root() if root is None else root) / "shelves" / f"{scene_seed}-{n_goals}{suffix}"


def scene_files(
    scene_seed: int = DEFAULT_SCENE_SEED,
    n_goals: int = DEFAULT_N_GOALS,
    demos_per_task: int = DEMOS_PER_TASK,
    root: Path | None = None,
) -> SceneFiles:
    """The cached files of a seed's scene, generated first if the cache lacks them.

    A ValueError names a bad ``scene_seed`` or ``n_goals`` and the valid range; a
    :class:`~pvf_gym.scene.generate.SceneError` a seed with no valid layout.
    """
    scene_seed, n_goals = check_family_args(scene_seed, n_goals)
    if isinstance(demos_per_task, bool) or not isinstance(demos_per_task, int) or demos_per_task < 2:
        raise ValueError(f"demos_per_task={demos_per_task!r} must be an integer >= 2 (a guide "
                         "needs at least 2 demos)")  # fmt: skip
    folder = scene_folder(scene_seed, n_goals, demos_per_task, root)
    if _complete(folder, demos_per_task):
        return SceneFiles(folder, generated=False)
    folder.parent.mkdir(parents=True, exist_ok=True)
    for stale in folder.parent.glob(f".{folder.name}.*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)
    work = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=folder.parent))
    try:
        _generate(work, scene_seed, n_goals, demos_per_task)
        if folder.exists():  # an older format, or a folder another process just finished
            if _complete(folder, demos_per_task):
                shutil.rmtree(work)
                return SceneFiles(folder, generated=False)
            shutil.rmtree(folder)
        os.rename(work, folder)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return SceneFiles(folder, generated=True)


def _generate(work: Path, scene_seed: int, n_goals: int, demos_per_task: int) -> None:
    """Write a scene's files into ``work``: the scene, the maker's demos and guides, the layout."""
    os.chmod(work, 0o777 & ~_umask())  # mkdtemp's 0700, widened as a new folder would be
    name, maker = guide_maker()
    made: dict[str, Any] = {}

    def demonstrate(xml_file: Path) -> None:
        made.update(maker(xml_file, work, demos_per_task))

    layout = draw_scene(scene_seed, n_goals, work / "scene.xml", accept=demonstrate)
    missing = [f for f in ("demos.npz", "guides.npz") if not (work / f).is_file()]
    if missing:
        raise RuntimeError(f"guide maker {name} wrote no {' or '.join(missing)} in {work}")
    write_json_atomic(work / "layout.json", {
        "format_version": CACHE_FORMAT, "generator": "pvf_gym.scene.family.draw_scene",
        "guide_maker": name, "demos_per_task": demos_per_task, "made": made,
        **layout.record(),
    })  # fmt: skip


def _family_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """The CupboardEnv kwargs of a family env: the cached scene and guides, the rest as given."""
    own = [k for k in OWN_KWARGS if k in kwargs]
    if own:
        raise ValueError(
            f"pvf_gym/Shelves-v0 sets {', '.join(own)} itself from scene_seed and n_goals; "
            "use pvf_gym/Cupboard-v0 with xml_file= and guides= for a scene of your own"
        )
    files = scene_files(kwargs.pop("scene_seed", DEFAULT_SCENE_SEED),
                        kwargs.pop("n_goals", DEFAULT_N_GOALS))  # fmt: skip
    return {"xml_file": str(files.xml_file), "guides": str(files.guides), **kwargs}


def make_shelves(**kwargs: Any) -> Any:
    """The entry point of ``pvf_gym/Shelves-v0``: a CupboardEnv on the seed's cached scene."""
    from pvf_gym.envs.cupboard import CupboardEnv

    return CupboardEnv(**_family_kwargs(kwargs))


def make_shelves_vector(num_envs: int = 1, **kwargs: Any) -> Any:
    """The vector entry point of ``pvf_gym/Shelves-v0``: the native vector env on the same scene."""
    from pvf_gym.envs.vector import CupboardVectorEnv

    return CupboardVectorEnv(num_envs=num_envs, **_family_kwargs(kwargs))
