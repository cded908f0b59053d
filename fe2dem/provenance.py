"""Which code made a result: the package version and the git commit of the checkout.

Both are read without running anything (no ``git`` binary needed: a minimal Debian root
has none), and both are ``None`` where they cannot be found (an installed wheel, a
tarball).
"""

from __future__ import annotations

from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]


def package_version() -> str | None:
    """The installed distribution's version, else ``pyproject.toml``'s, else None."""
    from importlib import metadata
    try:
        return metadata.version("fe2dem")
    except metadata.PackageNotFoundError:
        pass
    try:
        import tomllib
        with open(CHECKOUT / "pyproject.toml", "rb") as f:
            return tomllib.load(f)["project"]["version"]
    except (OSError, KeyError, ValueError):
        return None


def _git_dir(top: Path) -> Path | None:
    dot = top / ".git"
    if dot.is_dir():
        return dot
    if dot.is_file():                                   # a worktree or submodule
        text = dot.read_text().strip()
        if text.startswith("gitdir:"):
            gd = Path(text[len("gitdir:"):].strip())
            return gd if gd.is_absolute() else (top / gd).resolve()
    return None


def _resolve(git_dir: Path, ref: str) -> str | None:
    common = git_dir
    if (git_dir / "commondir").is_file():
        common = (git_dir / (git_dir / "commondir").read_text().strip()).resolve()
    for d in (git_dir, common):
        if (d / ref).is_file():
            return (d / ref).read_text().strip()
    packed = common / "packed-refs"
    if packed.is_file():
        for line in packed.read_text().splitlines():
            sha, _, name = line.partition(" ")
            if name.strip() == ref:
                return sha
    return None


def git_commit(top: Path = CHECKOUT) -> str | None:
    """The commit checked out in ``top`` (HEAD), or None when it is not a git checkout
    or its git folder cannot be read."""
    try:
        git_dir = _git_dir(top)
        if git_dir is None:
            return None
        head = (git_dir / "HEAD").read_text().strip()
        if head.startswith("ref:"):
            return _resolve(git_dir, head[len("ref:"):].strip())
        return head or None
    except OSError:
        return None
