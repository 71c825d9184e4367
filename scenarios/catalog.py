"""The scenario suite on disk: which folders hold a scenario, found by name. Used by the suite
benchmark and the tests, for bundled and users' folders; whether a start is sound is
`Scenario.start_problems`."""

from __future__ import annotations

from pathlib import Path

SCENARIO_FILE = "scenario.yaml"
BUNDLED = Path(__file__).parent  # the scenarios shipped with the stack


class CatalogError(ValueError):
    """A scenarios folder that does not exist or holds no scenario, or an unknown name."""


def find(folder: str | Path) -> dict[str, Path]:
    """name -> scenario.yaml of every immediate sub-folder of `folder` that holds one, sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CatalogError(f"{folder}: no such folder")
    found = {p.parent.name: p for p in sorted(folder.glob(f"*/{SCENARIO_FILE}"))}
    if not found:
        raise CatalogError(f"{folder}: no sub-folder holds a {SCENARIO_FILE}")
    return found


def select(found: dict[str, Path], names: list[str] | None) -> dict[str, Path]:
    """The named scenarios (all when `names` is empty), in the order given."""
    if not names:
        return found
    unknown = [n for n in names if n not in found]
    if unknown:
        raise CatalogError(f"no scenario named {', '.join(unknown)}; known: {', '.join(found)}")
    return {n: found[n] for n in dict.fromkeys(names)}
