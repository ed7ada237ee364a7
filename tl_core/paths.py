"""Where the project's files are.

- `data_dir()`: where runs are stored by default, the user's data directory.
- `data_folder()`: the shipped data, `static/` (checkpoints) and `lessons/`. They sit at the
  top of the repository; an installed wheel carries them inside its packages, as
  `tl_core/_static` and `app/_lessons` (the mapping is in pyproject.toml). A checkout,
  editable install included, uses its own folders, so what `tl static build` writes lands in
  the repository.
"""

from __future__ import annotations

import os
from importlib.util import find_spec
from pathlib import Path


def data_dir() -> Path:
    """$TL_DATA_DIR, else $XDG_DATA_HOME/time-limits-rl, else ~/.local/share/time-limits-rl."""
    if os.environ.get("TL_DATA_DIR"):
        return Path(os.environ["TL_DATA_DIR"])
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "time-limits-rl"


PROJECT_NAME = "time-limits-rl"


def package_dir(package: str) -> Path:
    """The directory of a regular package, its links followed (the link tree of a strict
    editable install leads back to the checkout)."""
    spec = find_spec(package)
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(f"no regular package {package!r}", name=package)
    return Path(spec.origin).resolve().parent


def is_checkout(root: Path) -> bool:
    """Whether `root` is this project's source tree (its pyproject.toml names the project)."""
    try:
        text = (root / "pyproject.toml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return f'name = "{PROJECT_NAME}"' in text


def data_folder(package: str, name: str) -> Path:
    """The folder `name` that belongs to `package`: the checkout's top-level `name/` when the
    package is imported from a checkout, else the installed copy `<package>/_<name>`."""
    here = package_dir(package)
    if is_checkout(here.parent):
        return here.parent / name
    return here / f"_{name}"
