"""Isolated-object grasping: one random object at a random pose per attempt, picked into the basket.

    python -m drake_manip.scenarios.isolated           # 200 attempts, shipped weights
"""

from __future__ import annotations

from drake_manip.protocols.runner import run_protocol
from drake_manip.protocols.settings import parser


def main(argv: list[str] | None = None) -> dict:
    args = parser(__doc__.splitlines()[0], objects=1, runs=200).parse_args(argv)
    return run_protocol(args, name="isolated", objects_per_run=1, clutter=False)



def cli() -> None:
    """Console entry point (pyproject.toml): `main` for its effect, since sys.exit would print
    the results it returns."""
    main()


if __name__ == "__main__":
    main()
