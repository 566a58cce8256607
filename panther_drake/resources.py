"""Where the package's models and data live, and how Drake finds them."""

from __future__ import annotations

from pathlib import Path

from pydrake.multibody.parsing import Parser

PACKAGE_NAME = "panther_drake"
PACKAGE_ROOT = Path(__file__).resolve().parent
MODELS_DIR = PACKAGE_ROOT / "models"


def register_package(parser: Parser) -> None:
    """Makes ``package://panther_drake/...`` URLs resolvable by ``parser``."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(PACKAGE_ROOT))


def model_url(filename: str) -> str:
    """``package://`` URL of a model file in ``panther_drake/models``."""
    if not (MODELS_DIR / filename).is_file():
        raise FileNotFoundError(f"no model named {filename!r} in {MODELS_DIR}")
    return f"package://{PACKAGE_NAME}/models/{filename}"
