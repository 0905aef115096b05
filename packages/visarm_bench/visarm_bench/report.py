"""Where benchmark results go, and how they are written."""

from __future__ import annotations

import json
from pathlib import Path

#: the shipped results (markdown + JSON), one pair per experiment
RESULTS = Path(__file__).resolve().parents[1] / "results"


def write_report(
    report: dict, text: str, json_path: Path | None, md_path: Path | None, echo: bool = True
) -> dict:
    """A benchmark's results: the JSON (numbers) and the markdown summary, which is also
    printed (``echo``)."""
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(report, indent=1) + "\n")
    if md_path:
        Path(md_path).write_text(text)
    if echo:
        print(text)
    return report
