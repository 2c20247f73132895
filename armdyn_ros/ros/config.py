"""Where the package's configuration lives, and ``urdf_path`` resolution (one finder for all).

The bundled ``config/`` folder is looked up in the ament index, then the
venv's ``share/armdyn_ros/config``, then the source tree; ``urdf_path``
relative to the working directory, the ``--params-file`` folders, then those.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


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
