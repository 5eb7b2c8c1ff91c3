"""The main job: a UR5e clears a cluttered table into a basket, every grasp chosen by GR-ConvNet.

    python -m drake_manip.scenarios.clutter            # 10 objects, shipped weights, headless
Drops the objects into a box, removes it, then observe → detect → pick → place until the table
is clear or 10 attempts in a row fail (section 5.6). Writes results.json to --out.
"""

from __future__ import annotations

from drake_manip.protocols.runner import run_protocol
from drake_manip.protocols.settings import parser


def main(argv: list[str] | None = None) -> dict:
    args = parser(__doc__.splitlines()[0], objects=10, runs=1).parse_args(argv)
    return run_protocol(args, name="clutter", objects_per_run=args.objects, clutter=True)



def cli() -> None:
    """Console entry point (pyproject.toml): `main` for its effect, since sys.exit would print
    the results it returns."""
    main()


if __name__ == "__main__":
    main()
