"""Model files of the dual-arm assembly workcell, as the Drake package ``lfd_models``.

Files are addressed as ``package://lfd_models/<path>``; :func:`add_package` makes a
Drake parser resolve them without any network access.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["MODELS_DIR", "PACKAGE_NAME", "add_package", "resolve"]

MODELS_DIR = Path(__file__).resolve().parent
PACKAGE_NAME = "lfd_models"
_PREFIX = f"package://{PACKAGE_NAME}/"


def add_package(parser) -> None:
    """Register ``lfd_models`` with a ``pydrake.multibody.parsing.Parser``."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(MODELS_DIR))


def resolve(url: str) -> Path:
    """The file behind a ``package://lfd_models/...`` URL or a plain path."""
    if url.startswith(_PREFIX):
        return MODELS_DIR / url[len(_PREFIX):]
    if url.startswith("package://"):
        raise ValueError(
            f"{url}: only package://{PACKAGE_NAME}/ URLs resolve offline; "
            "give a file path or a package://lfd_models/ URL"
        )
    return Path(url).expanduser().resolve()
