"""Where the package's configuration lives, ``urdf_path`` resolution and the params-file reader.

One finder and one reader for all: the bundled ``config/`` folder is looked
up in the ament index, then the venv's ``share/armdyn_ros/config``, then the
source tree; ``urdf_path`` relative to the working directory, the
``--params-file`` folders, then those (the node's rule).  ``read_params_file``
reads a per-robot YAML as the node would get it from ``--params-file``, for
the sim's and node's helpers, ``armdyn check``, the demo plots and ``armdyn
bag analyze``.  No rclpy here (the recordings import it without ROS).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..core.settings import flatten


def params_file_folders(argv=None) -> list[Path]:
    """Folders of every ``--params-file`` argument on the command line."""
    argv = sys.argv if argv is None else argv
    return [Path(argv[i + 1]).resolve().parent for i, arg in enumerate(argv[:-1])
            if arg == "--params-file"]


def package_config_folders() -> list[Path]:
    """The installed share/armdyn_ros/config (ament index, then sys.prefix) and the source tree's."""
    folders = []
    try:
        from ament_index_python.packages import get_package_share_directory
        folders.append(Path(get_package_share_directory("armdyn_ros")) / "config")
    except Exception:  # no ament index in this environment (plain venv)
        pass
    folders.append(Path(sys.prefix) / "share" / "armdyn_ros" / "config")
    folders.append(Path(__file__).resolve().parents[2] / "config")
    return folders


def resolve_urdf_path(value: str, argv=None) -> str:
    """An absolute path for ``urdf_path``; ``ValueError`` (naming only the given value) if absent."""
    path = Path(os.path.expanduser(value))
    if path.is_absolute():
        candidates = [path]
    else:
        folders = [Path.cwd()] + params_file_folders(argv) + package_config_folders()
        candidates = [folder / path for folder in folders]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    if any(candidate.is_dir() for candidate in candidates):
        raise ValueError(f"urdf_path: '{value}' is a directory, expected a URDF file")
    raise ValueError(f"urdf_path: '{value}' not found (looked in the working directory, the "
                     "--params-file folders and the armdyn_ros config folder)")


def config_folder(marker: str = "ur5e.yaml") -> Path:
    """The first package config folder that holds ``marker`` (resolved); ``FileNotFoundError`` otherwise."""
    for folder in package_config_folders():
        if (folder / marker).is_file():
            return folder.resolve()
    raise FileNotFoundError("the bundled armdyn_ros config/ folder was not found")


@dataclass(frozen=True)
class ParamsFile:
    """A per-robot YAML: its ``path`` and its flat ``parameters`` (dotted names, as rclpy declares)."""

    path: str
    parameters: dict

    @property
    def robot_description(self) -> str:
        """The YAML's ``robot_description`` URDF text ('' when not set)."""
        value = self.parameters.get("robot_description")
        return value if isinstance(value, str) and value.strip() else ""

    def urdf_path(self) -> str | None:
        """The absolute ``urdf_path`` by the node's rule with this file as its ``--params-file``
        (None when not set); ``ValueError`` naming the value when no such file exists."""
        value = self.parameters.get("urdf_path")
        if not value:
            return None
        if not isinstance(value, str):
            raise ValueError(f"urdf_path: expected a string, got {type(value).__name__}")
        return resolve_urdf_path(value, ["--params-file", self.path])


def read_params_file(path) -> ParamsFile:
    """The ``ros__parameters`` of the first node section that has them (e.g. ``/**``) of a
    params YAML; ``ValueError`` starting with the path otherwise."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read YAML ({type(exc).__name__}: {exc})") from None
    if isinstance(doc, dict):
        for value in doc.values():
            if isinstance(value, dict) and isinstance(value.get("ros__parameters"), dict):
                return ParamsFile(str(path), flatten(value["ros__parameters"]))
    raise ValueError(f"{path}: no '<node>: ros__parameters:' mapping")
