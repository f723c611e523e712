"""The ``pvf`` console script's entry point: importing it loads no CLI and no plotting.

Spawned benchmark workers re-import the parent's main script, which for ``pvf`` imports
:mod:`pvf_gym.console`; what that import loads, every worker carries.
"""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import entry_points

import pytest

from pvf_gym.console import main


def test_the_installed_console_script_is_the_light_entry_point() -> None:
    (pvf,) = entry_points(group="console_scripts", name="pvf")
    assert pvf.value == "pvf_gym.console:main"


def test_importing_the_entry_point_loads_neither_the_cli_nor_matplotlib() -> None:
    probe = (
        "import sys, pvf_gym.console; "
        "print(sorted(m for m in ('pvf_gym.cli', 'matplotlib', 'pandas') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_entry_point_runs_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    import pvf_gym

    assert pvf_gym.__version__ in capsys.readouterr().out
