"""Shared output of the benchmarks: a printed table and a JSON file of the same rows."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path


def write_report(name: str, rows: list[dict], out: Path, notes: dict | None = None) -> Path:
    """Print `rows` as an aligned table and write them, with machine facts, to `out`/`name`.json."""
    keys = list(dict.fromkeys(k for row in rows for k in row))
    widths = {k: max(len(k), *(len(_cell(r.get(k))) for r in rows)) for k in keys}
    print("  ".join(k.ljust(widths[k]) for k in keys))
    for row in rows:
        print("  ".join(_cell(row.get(k)).ljust(widths[k]) for k in keys))
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps({
        "benchmark": name,
        "when": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "machine": {"python": platform.python_version(), "processor": platform.processor(),
                    "cpus": __import__("os").cpu_count()},
        "notes": notes or {},
        "rows": rows,
    }, indent=2))
    print(f"wrote {path}")
    return path


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)
