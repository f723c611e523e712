"""A non-editable install, used from outside the repo, can make the env.

The wheel is built from this checkout and installed into a fresh venv with no
dependencies; the dependencies are borrowed from the test's own interpreter through a
``.pth`` path entry, so the only copy of ``pvf_gym`` the fresh venv can import is the one
inside the wheel. That proves the MJCF and guide files ship with the package.
"""

from __future__ import annotations

import re
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


WARNING_CLASS = re.compile(r"\b\w*(Warning|Deprecat\w*)\b")
"""A Python warning in the build's output (``BuildBackendWarning``,
``SetuptoolsDeprecationWarning``, ...); distutils' lower-case "warning: byte-compiling is
disabled" notes are not warnings of the configuration."""


def test_wheel_install_outside_repo_makes_the_env(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-v",
         "-w", str(wheels), str(REPO)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    # The configuration builds without a setuptools warning (the license was a deprecated
    # TOML table, the operator folders data outside any declared package).
    warned = [line for line in (build.stdout + build.stderr).splitlines()
              if WARNING_CLASS.search(line)]  # fmt: skip
    assert warned == []
    wheel = next(wheels.glob("pvf_gym-*.whl"))
    with zipfile.ZipFile(wheel) as archive:
        shipped = set(archive.namelist())
    for model in sorted((REPO / "assets" / "operators").glob("*/*")):
        assert f"pvf_gym/assets/operators/{model.parent.name}/{model.name}" in shipped
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()  # fmt: skip
    # Install the wheel by unpacking it: a wheel is a zip laid out for site-packages.
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", site, str(wheel)],
        check=True,
    )
    (Path(site) / "borrowed_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    script = (
        "import gymnasium as gym, pvf_gym, pathlib;"
        "import pvf_gym.paths as p;"
        "assert 'site-packages' in str(pathlib.Path(pvf_gym.__file__)), pvf_gym.__file__;"
        "env = gym.make('pvf_gym/Cupboard-v0');"
        "obs, info = env.reset(seed=0);"
        "obs, r, term, trunc, info = env.step(env.action_space.sample());"
        "print(pvf_gym.__file__, p.asset_path('cupboard.xml'))"
    )
    out = subprocess.run(
        [str(py), "-c", script], cwd=tmp_path, check=True, capture_output=True, text=True,
        env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )  # fmt: skip
    installed_file, asset = out.stdout.split()
    assert installed_file.startswith(site), "pvf_gym was imported from the repo, not the wheel"
    assert asset.startswith(site)


def test_every_operator_folder_is_a_declared_package() -> None:
    """A new folder under assets/operators/ must be listed in pyproject.toml's packages,
    with package data, or setuptools warns at install (and leaves its files out)."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {f"pvf_gym.assets.operators.{d.name}"
               for d in (REPO / "assets" / "operators").iterdir() if d.is_dir()}  # fmt: skip
    assert folders <= set(config["packages"])
    assert folders <= set(config["package-data"])


def test_the_license_is_an_spdx_expression() -> None:
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT"
