"""Generate ``stewart_platform.urdf`` from the design numbers below.

The URDF is the one source of geometry, masses, inertias and stroke for stewart-dyn;
this script only documents where its numbers come from and rewrites it reproducibly:

    python urdf/make_urdf.py            # rewrites urdf/stewart_platform.urdf

Design numbers (SI units):

* Anchor layout: semi-regular 6-6 hexapod, base joint circle radius 1.0 m, top joint
  circle radius 0.6 m, anchors in pairs 2 x 10 deg apart about the pair centres (base
  pairs at 0, 120, 240 deg; top pairs at 60, 180, 300 deg), the usual motion-base
  layout of driving simulators (joint circles as for a 500-1000 kg payload cockpit).
* Home (mid-stroke) pose: platform joint plane 1.0 m above the base joint plane.
  The leg length there (1.2006 m) is the mid-stroke length; stroke +-0.25 m.
* Cylinders: bore 63 mm, rod 36 mm (ISO 3320 standard sizes), 500 mm stroke.
  Barrel: steel tube 63/76 mm, 0.75 m long, with end caps, trunnion and ports, 18 kg.
  Rod: 36 mm steel rod 0.80 m (6.4 kg) + piston, rod eye and the oil moving with it: 10 kg.
  Universal-joint cross: 1.5 kg.
* Moving platform: welded aluminium frame on the 0.6 m joint circle, 45 kg; cockpit
  payload of a small research driving simulator (seat, steering wheel and pedals, a
  light driver or test dummy) 80 kg with its centre of mass 0.35 m above the platform
  joint plane. The payload is chosen so that the per-leg
  equivalent mass at the home pose (the diagonal of J^-T M J^-1, see ``stewart-dyn
  info``) lies in the range of the paper's Table 1 (74-103 kg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

BASE_RADIUS = 1.0  # m
TOP_RADIUS = 0.6  # m
HALF_PAIR_ANGLE = np.deg2rad(10.0)  # rad
HOME_HEIGHT = 1.0  # m
STROKE_HALF = 0.25  # m

BARREL = dict(mass=18.0, length=0.75, radius_out=0.038, radius_in=0.0315, com=0.34)
ROD = dict(mass=10.0, length=0.80, radius=0.018, com=0.46)  # com: distance below the top
CROSS = dict(mass=1.5, size=0.08)
PLATFORM = dict(mass=45.0, radius=0.7, thickness=0.06)
COCKPIT = dict(mass=80.0, size=(0.8, 0.6, 0.7), com_height=0.35)
MAX_FORCE = 65.0e3  # N, 21 MPa on the 63 mm piston
MAX_SPEED = 0.5  # m/s


def anchor_angles() -> tuple[np.ndarray, np.ndarray]:
    """Base and platform anchor angles (rad) of legs 1..6."""
    phi = HALF_PAIR_ANGLE
    base, top = [], []
    for k in range(3):
        c_base, c_top = 2 * np.pi * k / 3, 2 * np.pi * k / 3 + np.pi / 3
        base += [c_base + phi, c_base + 2 * np.pi / 3 - phi]
        top += [c_top - phi, c_top + phi]
    return np.array(base), np.array(top)


def rot_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = np.arcsin(-R[2, 0])
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def fmt(v) -> str:
    return " ".join(f"{x:.12g}" for x in np.atleast_1d(v))


def cylinder_inertia(mass: float, r_out: float, length: float, r_in: float = 0.0) -> tuple:
    """(ixx, iyy, izz) of a (thick-walled) cylinder about its centre, axis z."""
    izz = 0.5 * mass * (r_out**2 + r_in**2)
    ixx = mass * (3 * (r_out**2 + r_in**2) + length**2) / 12
    return ixx, ixx, izz


def inertial(mass: float, xyz, inertia: tuple) -> str:
    ixx, iyy, izz = inertia
    return (f'    <inertial>\n      <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
            f'      <mass value="{mass:.12g}"/>\n'
            f'      <inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/>\n'
            f'    </inertial>\n')


def visual(geometry: str, xyz=(0, 0, 0), color="0.6 0.6 0.6 1") -> str:
    return (f'    <visual>\n      <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
            f'      <geometry>{geometry}</geometry>\n'
            f'      <material name="rgba_{color.replace(" ", "_")}"><color rgba="{color}"/></material>\n'
            f'    </visual>\n')


def joint(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None) -> str:
    s = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    s += f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n'
    if axis is not None:
        s += f'    <axis xyz="{fmt(axis)}"/>\n'
    if limit is not None:
        lo, hi, effort, vel = limit
        s += f'    <limit lower="{lo:.12g}" upper="{hi:.12g}" effort="{effort:.12g}" velocity="{vel:.12g}"/>\n'
    return s + "  </joint>\n"


def build() -> str:
    th_b, th_t = anchor_angles()
    a = np.column_stack([BASE_RADIUS * np.cos(th_b), BASE_RADIUS * np.sin(th_b), np.zeros(6)])
    b = np.column_stack([TOP_RADIUS * np.cos(th_t), TOP_RADIUS * np.sin(th_t), np.zeros(6)])
    d_home = b + np.array([0, 0, HOME_HEIGHT]) - a
    l_mid = np.linalg.norm(d_home, axis=1)
    assert np.allclose(l_mid, l_mid[0])
    out = ['<?xml version="1.0"?>\n',
           "<!-- Hydraulic 6-UPS Stewart platform of a vehicle driving simulator.\n"
           "     Generated by urdf/make_urdf.py, which documents every number. SI units.\n"
           "     Tree: base_link -> platform (6 DOF: x, y, z, then yaw gamma, pitch beta, roll alpha,\n"
           "     so that R = Rz(gamma) Ry(beta) Rx(alpha) and the joint rates are the Euler rates)\n"
           "     and base_link -> leg{j}: U joint (leg{j}_u1 about x, leg{j}_u2 about y) -> barrel\n"
           "     -> prismatic (cylinder, zero at mid-stroke) -> rod.  URDF cannot close loops: the\n"
           "     spherical joint of each leg pairs frame leg{j}_top with frame platform_anchor{j}. -->\n",
           '<robot name="stewart_platform">\n']
    out.append('  <link name="base_link">\n' + inertial(500.0, (0, 0, -0.05), (150.0, 150.0, 300.0))
               + visual(f'<cylinder radius="{BASE_RADIUS + 0.1}" length="0.05"/>', (0, 0, -0.025), "0.3 0.3 0.35 1")
               + "  </link>\n")
    # Platform pose chain: x, y, z, yaw, pitch, roll (massless intermediate frames).
    chain = [("platform_x", "prismatic", (1, 0, 0), (-0.5, 0.5)),
             ("platform_y", "prismatic", (0, 1, 0), (-0.5, 0.5)),
             ("platform_z", "prismatic", (0, 0, 1), (0.5, 1.5)),
             ("platform_yaw", "revolute", (0, 0, 1), (-0.8, 0.8)),
             ("platform_pitch", "revolute", (0, 1, 0), (-0.6, 0.6)),
             ("platform_roll", "revolute", (1, 0, 0), (-0.6, 0.6))]
    parent = "base_link"
    for i, (name, kind, axis, lim) in enumerate(chain):
        child = "platform" if i == len(chain) - 1 else f"{name}_link"
        if child != "platform":
            out.append(f'  <link name="{child}"/>\n')
        out.append(joint(name, kind, parent, child, axis=axis, limit=(*lim, 1e9, 10.0)))
        parent = child
    plate_i = cylinder_inertia(PLATFORM["mass"], PLATFORM["radius"], PLATFORM["thickness"])
    out.append('  <link name="platform">\n' + inertial(PLATFORM["mass"], (0, 0, 0.04), plate_i)
               + visual(f'<cylinder radius="{PLATFORM["radius"]}" length="{PLATFORM["thickness"]}"/>',
                        (0, 0, 0.04), "0.75 0.75 0.8 1") + "  </link>\n")
    sx, sy, sz = COCKPIT["size"]
    m = COCKPIT["mass"]
    box_i = (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)
    out.append('  <link name="cockpit">\n' + inertial(m, (0, 0, 0), box_i)
               + visual(f'<box size="{fmt(COCKPIT["size"])}"/>', (0, 0, 0), "0.8 0.2 0.1 0.6") + "  </link>\n")
    out.append(joint("cockpit_mount", "fixed", "platform", "cockpit", xyz=(0, 0, COCKPIT["com_height"])))
    barrel_i = cylinder_inertia(BARREL["mass"], BARREL["radius_out"], BARREL["length"], BARREL["radius_in"])
    rod_i = cylinder_inertia(ROD["mass"], ROD["radius"], ROD["length"])
    cross_i = (CROSS["mass"] * CROSS["size"] ** 2 / 6,) * 3
    for j in range(6):
        n = j + 1
        out.append(f'  <link name="platform_anchor{n}"/>\n')
        out.append(joint(f"platform_anchor{n}_mount", "fixed", "platform", f"platform_anchor{n}", xyz=b[j]))
        u = d_home[j] / l_mid[j]
        x0 = np.cross([0, 0, 1], u)
        x0 /= np.linalg.norm(x0)
        R0 = np.column_stack([x0, np.cross(u, x0), u])
        out.append(f'  <link name="leg{n}_base_anchor"/>\n')
        out.append(joint(f"leg{n}_base_mount", "fixed", "base_link", f"leg{n}_base_anchor",
                         xyz=a[j], rpy=rot_to_rpy(R0)))
        out.append(f'  <link name="leg{n}_cross">\n' + inertial(CROSS["mass"], (0, 0, 0), cross_i)
                   + visual(f'<box size="{CROSS["size"]} {CROSS["size"]} {CROSS["size"]}"/>') + "  </link>\n")
        out.append(joint(f"leg{n}_u1", "revolute", f"leg{n}_base_anchor", f"leg{n}_cross",
                         axis=(1, 0, 0), limit=(-1.0, 1.0, 1e9, 10.0)))
        out.append(f'  <link name="leg{n}_cylinder">\n'
                   + inertial(BARREL["mass"], (0, 0, BARREL["com"]), barrel_i)
                   + visual(f'<cylinder radius="{BARREL["radius_out"]}" length="{BARREL["length"]}"/>',
                            (0, 0, BARREL["length"] / 2), "0.2 0.3 0.7 1") + "  </link>\n")
        out.append(joint(f"leg{n}_u2", "revolute", f"leg{n}_cross", f"leg{n}_cylinder",
                         axis=(0, 1, 0), limit=(-1.0, 1.0, 1e9, 10.0)))
        out.append(f'  <link name="leg{n}_rod">\n'
                   + inertial(ROD["mass"], (0, 0, -ROD["com"]), rod_i)
                   + visual(f'<cylinder radius="{ROD["radius"]}" length="{ROD["length"]}"/>',
                            (0, 0, -ROD["length"] / 2), "0.85 0.85 0.85 1") + "  </link>\n")
        out.append(joint(f"leg{n}_prismatic", "prismatic", f"leg{n}_cylinder", f"leg{n}_rod",
                         xyz=(0, 0, l_mid[j]), axis=(0, 0, 1),
                         limit=(-STROKE_HALF, STROKE_HALF, MAX_FORCE, MAX_SPEED)))
        out.append(f'  <link name="leg{n}_top"/>\n')
        out.append(joint(f"leg{n}_top_mount", "fixed", f"leg{n}_rod", f"leg{n}_top"))
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    path = Path(__file__).with_name("stewart_platform.urdf")
    path.write_text(build())
    print(f"wrote {path}")
