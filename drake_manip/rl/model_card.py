"""Markdown model cards of RoManNet weights: how they were made and what was measured."""

from __future__ import annotations

import math
import os
import shlex
import sys
from pathlib import Path
from typing import Mapping


def _cell(value) -> str:
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def metrics_table(metrics: Mapping[str, Mapping[str, object]]) -> str:
    """A markdown table with a row per section of `metrics` and a column per metric name."""
    columns = list(dict.fromkeys(k for row in metrics.values() for k in row))
    lines = ["| | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(_cell(row.get(c, "")) for c in columns) + " |" for name, row in metrics.items()]
    return "\n".join(lines)


def card_path(weights: str | os.PathLike) -> Path:
    """The model card beside a weights file: same name, ``.md``."""
    return Path(weights).with_suffix(".md")


def write_model_card(weights: str | os.PathLike, *, command: str, environment: Mapping[str, object], seed: int,
                     iterations: int, metrics: Mapping[str, Mapping[str, object]], notes: str = "") -> Path:
    """Write the markdown model card of `weights`: how it was made (command, env, seed, iterations)
    and what was measured (`metrics`: section → metric → value). Returns the card's path."""
    path = card_path(weights)
    env_lines = "\n".join(f"- {k}: {v}" for k, v in environment.items())
    text = (f"# RoManNet weights `{Path(weights).name}`\n\n"
            f"Written with `drake_manip.models.romannet.save_romannet` (architecture in the file's metadata).\n\n"
            f"## Command\n\n```\n{command}\n```\n\n## Data / environment\n\n{env_lines}\n\n"
            f"## Training\n\n- seed: {seed}\n- iterations: {iterations}\n\n"
            f"## Metrics measured\n\n{metrics_table(metrics)}\n")
    if notes:
        text += f"\n{notes}\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def append_card_section(card: str | os.PathLike, title: str, command: str,
                        metrics: Mapping[str, Mapping[str, object]]) -> Path:
    """Add a section (e.g. an evaluation's results, with the command that produced them) to a card."""
    card = Path(card)
    with open(card, "a") as f:
        f.write(f"\n## {title}\n\n```\n{command}\n```\n\n{metrics_table(metrics)}\n")
    return card


def command_line() -> str:
    """This process's command line, shell-quoted, for model cards."""
    return shlex.join([Path(sys.executable).name, *sys.argv])
