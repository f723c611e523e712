"""Guides: the rails of the virtual mechanisms (eq. 1, 2) and their tubes (eq. 22).

* :class:`SplineGuides`: hand-placed via-points, the default until learned guides ship.
* :class:`GuideLibrary`: one :class:`GMM` per task, evaluated by GMR, learned from
  demonstrations with :func:`learn_library`.
* :func:`grow_library`: a library that grows demo by demo
  (a new guide or an update of the most likely one).
* :func:`load_guides`: open either kind of file (``.json`` or ``.npz``).
* Demo IO: :func:`save_demos`, :func:`load_demos`, :func:`load_csv_folder`,
  :func:`save_csv_folder`, :class:`DemoSet`; :func:`convert_units` and
  :func:`check_plausible` for demos logged by someone else.
"""

from __future__ import annotations

from pvf_gym.guides.base import GuideSet
from pvf_gym.guides.demos import (
    DemoSet,
    check_plausible,
    convert_units,
    demos_sha256,
    load_csv_folder,
    load_demos,
    save_csv_folder,
    save_demos,
)
from pvf_gym.guides.gmr import GMM, PHASE_VAR_FLOOR, floor_phase_variance, gmr_reference
from pvf_gym.guides.grow import DemoReport, grow_library
from pvf_gym.guides.learn import cluster_purity, learn_library
from pvf_gym.guides.library import GuideLibrary, load_guides
from pvf_gym.guides.spline import SplineGuides

__all__ = [
    "GMM",
    "PHASE_VAR_FLOOR",
    "DemoReport",
    "DemoSet",
    "GuideLibrary",
    "GuideSet",
    "SplineGuides",
    "check_plausible",
    "cluster_purity",
    "convert_units",
    "demos_sha256",
    "floor_phase_variance",
    "gmr_reference",
    "grow_library",
    "learn_library",
    "load_csv_folder",
    "load_demos",
    "load_guides",
    "save_csv_folder",
    "save_demos",
]
