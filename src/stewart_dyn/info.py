"""A human-readable summary of a platform model (``stewart-dyn info``)."""

from __future__ import annotations

import numpy as np

from .platform import Platform


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    line = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def model_summary(plat: Platform) -> str:
    """Anchors, masses, stroke, home pose and per-leg equivalent mass at home (SI units)."""
    zero = np.zeros(6)
    Mt, _, Gt = plat.leg_space_dynamics(plat.home_pose, zero)
    legs = [[f"leg{j + 1}", *(f"{x:+.4f}" for x in plat.base_anchors[j]),
             *(f"{x:+.4f}" for x in plat.platform_anchors[j]),
             f"{plat.stroke[j, 0]:.4f}", f"{plat.stroke[j, 1]:.4f}",
             f"{Mt[j, j]:.2f}", f"{Gt[j]:.1f}"] for j in range(6)]
    model = plat.model
    bodies = [[name, f"{model.inertias[i].mass:.2f}"]
              for i, name in enumerate(model.names) if model.inertias[i].mass > 0]
    out = [
        f"URDF: {plat.urdf_path}",
        f"tree: {model.njoints - 1} joints, nv = {model.nv} (6 pose + 6 x 3 leg joints)",
        "home pose q = [x, y, z, alpha, beta, gamma] (m, rad): "
        + np.array2string(plat.home_pose, precision=6, suppress_small=True),
        "",
        "legs: base anchor a_j (base frame, m), platform anchor b_j (platform frame, m),",
        "      stroke (m), equivalent mass diag(J^-T M J^-1) at home (kg), holding force (N)",
        _table(["leg", "a_x", "a_y", "a_z", "b_x", "b_y", "b_z", "l_min", "l_max",
                "M_eq", "U_hold"], legs),
        "",
        "bodies (mass in kg, carried by each joint; fixed links merged):",
        _table(["joint", "mass"], bodies),
        f"total moving mass: {sum(model.inertias[i].mass for i in range(1, model.njoints)):.1f} kg",
    ]
    return "\n".join(out)
