"""SDFormat models authored for drake_manip, filled from scenario parameters.

The templates use `${name}` fields (string.Template); `render` fills them and refuses a template
whose fields are not all given, so a typo never yields a silently broken model.
"""

from __future__ import annotations

import string
from pathlib import Path

ASSETS_DIR = Path(__file__).parent
PACKAGE_XML = ASSETS_DIR / "package.xml"


def render(template: str, **fields) -> str:
    """Return the SDFormat text of `template` (a file name in this folder) with `fields` filled."""
    text = (ASSETS_DIR / template).read_text()
    try:
        return string.Template(text).substitute({k: _fmt(v) for k, v in fields.items()})
    except KeyError as e:
        raise ValueError(f"{ASSETS_DIR / template}: template field {e} was not given") from None


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def box_elements(name: str, size_xyz, center_xyz, rgba=(0.6, 0.6, 0.65, 1.0)) -> str:
    """A matching <visual>/<collision> pair for one box, for models assembled from boxes."""
    size = " ".join(_fmt(float(v)) for v in size_xyz)
    pose = " ".join(_fmt(float(v)) for v in center_xyz) + " 0 0 0"
    color = " ".join(_fmt(float(v)) for v in rgba)
    return (
        f'<visual name="{name}_visual"><pose>{pose}</pose>'
        f"<geometry><box><size>{size}</size></box></geometry>"
        f"<material><diffuse>{color}</diffuse></material></visual>\n"
        f'<collision name="{name}_collision"><pose>{pose}</pose>'
        f"<geometry><box><size>{size}</size></box></geometry>"
        "<drake:proximity_properties><drake:mu_dynamic>0.6</drake:mu_dynamic>"
        "<drake:mu_static>0.6</drake:mu_static><drake:rigid_hydroelastic/>"
        "</drake:proximity_properties></collision>\n"
    )


def bin_sdf(name: str, inner_size, wall: float) -> str:
    """An open bin with the given inner size (x, y, height) and wall thickness."""
    lx, ly, h = (float(v) for v in inner_size)
    ox, oy = lx + 2 * wall, ly + 2 * wall
    parts = [
        box_elements("floor", (ox, oy, wall), (0, 0, -wall / 2)),
        box_elements("wall_px", (wall, oy, h), ((lx + wall) / 2, 0, h / 2)),
        box_elements("wall_nx", (wall, oy, h), (-(lx + wall) / 2, 0, h / 2)),
        box_elements("wall_py", (lx, wall, h), (0, (ly + wall) / 2, h / 2)),
        box_elements("wall_ny", (lx, wall, h), (0, -(ly + wall) / 2, h / 2)),
    ]
    return render("bin.sdf", name=name, elements="".join(parts))
