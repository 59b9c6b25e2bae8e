"""Where things are: the repository root, and resolving user-given file paths."""

from __future__ import annotations

from pathlib import Path

from nodes.errors import UserError

REPO_ROOT = Path(__file__).resolve().parents[1]


def resolve(path: str | Path, what: str = "file", must_exist: bool = True) -> Path:
    """Resolve a user-given path: as given (absolute or relative to the working directory),
    else relative to the repository root (so ``rigs/makehuman/rig.yaml`` works from anywhere)."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        candidate = p
    elif (REPO_ROOT / p).exists():
        candidate = REPO_ROOT / p
    else:
        candidate = p
    if must_exist and not candidate.exists():
        raise UserError(f"{path}: {what} not found")
    return candidate.resolve() if candidate.exists() else candidate
