"""A small URDF writer, so that each robot's URDF is generated from its parameters.

The parameter dataclasses in this package are the single source of every
number in the models; ``models/*.urdf`` are the output of the
``*_urdf()`` generators, committed so they can be opened without Python, and a
test checks that the committed files equal the generated ones.  Regenerate with
``python -m panther_drake.robots.write_models``.

Drake URDF extensions used (see Drake's URDF parser documentation):
``drake:rotor_inertia`` and ``drake:gear_ratio`` on a transmission's actuator
(Drake adds ``gear_ratio**2 * rotor_inertia`` to the joint's diagonal of the
mass matrix), and ``drake:proximity_properties`` for compliant point contact.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DRAKE_NS = "http://drake.mit.edu"


def _fmt(values: Sequence[float] | float) -> str:
    if np.isscalar(values):
        return f"{float(values):.10g}"
    return " ".join(f"{float(v):.10g}" for v in values)


@dataclass(frozen=True)
class ContactMaterial:
    """Compliant point-contact properties of a collision geometry.

    Attributes:
        stiffness: point contact stiffness (N/m).
        dissipation: Hunt-Crossley dissipation (s/m), used by the TAMSI and
            lagged approximations.
        relaxation_time: linear dissipation time scale (s), used by SAP.
        mu_static: static Coulomb friction coefficient.
        mu_dynamic: dynamic Coulomb friction coefficient.
    """

    stiffness: float
    dissipation: float
    relaxation_time: float
    mu_static: float
    mu_dynamic: float


class UrdfWriter:
    """Builds a URDF document link by link and joint by joint."""

    def __init__(self, robot_name: str):
        ET.register_namespace("drake", DRAKE_NS)
        self._robot = ET.Element("robot", {"name": robot_name})

    def comment(self, text: str) -> None:
        self._robot.append(ET.Comment(f" {text} "))

    def material(self, name: str, rgba: Sequence[float]) -> None:
        mat = ET.SubElement(self._robot, "material", {"name": name})
        ET.SubElement(mat, "color", {"rgba": _fmt(rgba)})

    def link(
        self,
        name: str,
        mass: float,
        com: Sequence[float] = (0.0, 0.0, 0.0),
        inertia: np.ndarray | None = None,
        visuals: Sequence[tuple[str, dict, Sequence[float], str | None]] = (),
        collisions: Sequence[tuple[str, dict, Sequence[float], ContactMaterial | None]] = (),
    ) -> None:
        """Adds a link.

        Args:
            name: link name.
            mass: kg.  A zero-mass link gets no ``<inertial>`` (Drake accepts
                massless links that are not terminal in the tree).
            com: centre of mass in the link frame (m).
            inertia: 3x3 rotational inertia about the CoM, link-frame axes (kg m^2).
            visuals: ``(shape, attributes, xyz, material_name)`` tuples, e.g.
                ``("box", {"size": "0.1 0.1 0.1"}, (0, 0, 0), "grey")``.
            collisions: ``(shape, attributes, xyz, ContactMaterial | None)`` tuples.
        """
        link = ET.SubElement(self._robot, "link", {"name": name})
        if mass > 0.0:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", {"xyz": _fmt(com), "rpy": "0 0 0"})
            ET.SubElement(inertial, "mass", {"value": _fmt(mass)})
            I = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
            ET.SubElement(
                inertial,
                "inertia",
                {
                    "ixx": _fmt(I[0, 0]),
                    "ixy": _fmt(I[0, 1]),
                    "ixz": _fmt(I[0, 2]),
                    "iyy": _fmt(I[1, 1]),
                    "iyz": _fmt(I[1, 2]),
                    "izz": _fmt(I[2, 2]),
                },
            )
        for shape, attrs, xyz, material in visuals:
            vis = ET.SubElement(link, "visual")
            ET.SubElement(vis, "origin", {"xyz": _fmt(xyz), "rpy": "0 0 0"})
            geom = ET.SubElement(vis, "geometry")
            ET.SubElement(geom, shape, attrs)
            if material is not None:
                ET.SubElement(vis, "material", {"name": material})
        for shape, attrs, xyz, contact in collisions:
            col = ET.SubElement(link, "collision", {"name": f"{name}_collision"})
            ET.SubElement(col, "origin", {"xyz": _fmt(xyz), "rpy": "0 0 0"})
            geom = ET.SubElement(col, "geometry")
            ET.SubElement(geom, shape, attrs)
            if contact is not None:
                props = ET.SubElement(col, f"{{{DRAKE_NS}}}proximity_properties")
                for tag, value in (
                    ("point_contact_stiffness", contact.stiffness),
                    ("hunt_crossley_dissipation", contact.dissipation),
                    ("relaxation_time", contact.relaxation_time),
                    ("mu_static", contact.mu_static),
                    ("mu_dynamic", contact.mu_dynamic),
                ):
                    ET.SubElement(props, f"{{{DRAKE_NS}}}{tag}", {"value": _fmt(value)})

    def joint(
        self,
        name: str,
        kind: str,
        parent: str,
        child: str,
        xyz: Sequence[float] = (0.0, 0.0, 0.0),
        axis: Sequence[float] | None = None,
        lower: float | None = None,
        upper: float | None = None,
        effort: float | None = None,
        velocity: float | None = None,
        damping: float | None = None,
    ) -> None:
        """Adds a joint (``kind`` is a URDF joint type: revolute, continuous, prismatic...)."""
        joint = ET.SubElement(self._robot, "joint", {"name": name, "type": kind})
        ET.SubElement(joint, "parent", {"link": parent})
        ET.SubElement(joint, "child", {"link": child})
        ET.SubElement(joint, "origin", {"xyz": _fmt(xyz), "rpy": "0 0 0"})
        if axis is not None:
            ET.SubElement(joint, "axis", {"xyz": _fmt(axis)})
        limit = {}
        if lower is not None:
            limit["lower"] = _fmt(lower)
        if upper is not None:
            limit["upper"] = _fmt(upper)
        if effort is not None:
            limit["effort"] = _fmt(effort)
        if velocity is not None:
            limit["velocity"] = _fmt(velocity)
        if limit:
            ET.SubElement(joint, "limit", limit)
        if damping is not None:
            ET.SubElement(joint, "dynamics", {"damping": _fmt(damping)})

    def actuator(
        self,
        joint: str,
        rotor_inertia: float | None = None,
        gear_ratio: float | None = None,
    ) -> None:
        """Adds a transmission with an actuator on ``joint`` (effort limit from the joint)."""
        trans = ET.SubElement(
            self._robot, "transmission", {"name": f"{joint}_trans", "type": "SimpleTransmission"}
        )
        ET.SubElement(trans, "joint", {"name": joint})
        act = ET.SubElement(trans, "actuator", {"name": f"{joint}_motor"})
        if rotor_inertia is not None:
            ET.SubElement(act, f"{{{DRAKE_NS}}}rotor_inertia", {"value": _fmt(rotor_inertia)})
        if gear_ratio is not None:
            ET.SubElement(act, f"{{{DRAKE_NS}}}gear_ratio", {"value": _fmt(gear_ratio)})

    def to_string(self) -> str:
        ET.indent(self._robot, space="  ")
        return '<?xml version="1.0"?>\n' + ET.tostring(self._robot, encoding="unicode") + "\n"


def box_inertia(mass: float, size: Sequence[float]) -> np.ndarray:
    """Rotational inertia (kg m^2) of a solid box about its centre."""
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def rod_inertia_z(mass: float, length: float, radius: float) -> np.ndarray:
    """Rotational inertia of a solid cylinder along z about its centre."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.diag([transverse, transverse, 0.5 * mass * radius**2])
