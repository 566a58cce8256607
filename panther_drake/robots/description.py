"""Robot description files: a YAML :class:`~panther_drake.robots.quadruped.QuadrupedDescription`
per robot, and the URDF as the plant loads it.

A description names the URDF and says only what the URDF does not (the feet, the joint
order, the nominal stance, limits it lacks or gets wrong).  The shipped descriptions are
``models/robots/NAME.yaml`` (:data:`panther_drake.catalog.ROBOTS`): Panther's own URDF
and three community quadrupeds from the ``example-robot-data`` package (an optional
extra, ``pip install 'panther-drake[robots]'``).

Real URDFs need mending before Drake can run them as a quadruped; :func:`prepared_urdf`
does it on a copy (a file in the temporary directory named by its content), never on
the original:

- the 12 leg joints' ``<transmission>`` elements in the controllers' order (Drake
  numbers actuators in document order; Go1's URDF lists FR first), and new ones for
  joints with none when ``add_actuators`` (A1, Solo12);
- ``effort_limits`` / ``velocity_limits`` written into the joints' ``<limit>``, and
  ``rotor_inertia`` into the leg actuators (Drake's rotor inertia, gear ratio 1);
- with ``replace_collisions``, the URDF's collision geometry replaced by foot spheres
  and a base box with Drake's point-contact properties (Solo12's ``.stl`` collision
  meshes, which Drake's convex hull cannot read);
- relative mesh paths made absolute (the copy lives elsewhere);
- visual ``.stl`` meshes, which Drake's Meshcat does not draw (Solo12's), converted to
  ``.obj`` files in the temporary directory (:func:`stl_to_obj`).

A URDF that needs none of it is loaded as it is (Panther's).  This module imports only
the standard library, numpy and pydrake's YAML loader.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from panther_drake.errors import RobotDescriptionError
from panther_drake.robots.panther import PantherParams
from panther_drake.robots.quadruped import QuadrupedDescription
from panther_drake.robots.urdf import DRAKE_NS, ContactMaterial

#: The package ``example-robot-data`` URDFs refer to (``package://example-robot-data/...``).
EXAMPLE_ROBOT_DATA = "example-robot-data"
#: Mesh formats Drake's point contact can use for collision (through their convex hull).
COLLISION_MESH_FORMATS = (".obj", ".vtk", ".gltf")
#: The foot and body contact materials of the mended URDFs: Panther's
#: (:class:`~panther_drake.robots.panther.PantherParams`, chosen), the feet's stiffness
#: scaled with the mass (:data:`FOOT_STIFFNESS_PER_KG`).
FOOT_CONTACT: ContactMaterial = PantherParams().foot_contact
BODY_CONTACT: ContactMaterial = PantherParams().body_contact
#: Panther's foot stiffness per kg of robot mass (1e4 N/m for 5.5 kg), so that every
#: robot's feet deflect alike under its weight (about 1.3 mm per foot on four feet).
FOOT_STIFFNESS_PER_KG = FOOT_CONTACT.stiffness / PantherParams().total_mass


def descriptions_dir() -> Path:
    """The shipped descriptions: ``models/robots`` (``panther_drake/models/robots``)."""
    import importlib.resources

    return Path(str(importlib.resources.files("panther_drake.models"))) / "robots"


def example_robot_data_dir() -> Path | None:
    """The root of the installed ``example-robot-data`` package (its ``package.xml`` and
    ``robots/``), or ``None`` if it is not installed."""
    try:
        dist = importlib.metadata.distribution(EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        return None
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    return path if (path / "package.xml").is_file() else None


def load_description(source: str | Path) -> QuadrupedDescription:
    """The description named ``source``: a shipped robot (``panther``, ``go1``, ``a1``,
    ``solo12``; :data:`panther_drake.catalog.ROBOTS`) or a YAML file, loaded with
    ``yaml_load_typed`` (an unknown key is an error).  Relative ``urdf`` and
    ``packages`` paths are made relative to the file.

    Raises:
        RobotDescriptionError: no such robot or file, or a YAML that does not fit the
            schema, or a value :meth:`QuadrupedDescription.validate` rejects.
    """
    from pydrake.common.yaml import yaml_load_typed

    from panther_drake.catalog import ROBOTS

    text = str(source)
    if text in ROBOTS:
        path = descriptions_dir() / f"{text}.yaml"
    else:
        path = Path(text)
        if not path.is_file():
            raise RobotDescriptionError(f"robot description {text!r}: no such file; a "
                                        f"shipped robot is one of {', '.join(ROBOTS)}")
    try:
        d = yaml_load_typed(schema=QuadrupedDescription, filename=str(path))
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotDescriptionError(f"robot description {str(path)!r}: {first}") from None
    base = path.resolve().parent

    def resolve(p: str) -> str:
        return p if p.startswith("package://") or Path(p).is_absolute() else str(base / p)

    d.urdf = resolve(d.urdf) if d.urdf else d.urdf
    d.packages = {name: resolve(p) for name, p in d.packages.items()}
    return d.validate()


def package_paths(description: QuadrupedDescription) -> dict[str, str]:
    """Package name -> directory for parsing the description's URDF: ``panther_drake``,
    ``example-robot-data`` if installed, then the description's ``packages``."""
    from panther_drake.robots.loading import MODELS_DIR, PACKAGE_NAME

    paths = {PACKAGE_NAME: str(MODELS_DIR.parent)}
    erd = example_robot_data_dir()
    if erd is not None:
        paths[EXAMPLE_ROBOT_DATA] = str(erd)
    paths.update(description.packages)
    return paths


def urdf_file(description: QuadrupedDescription) -> Path:
    """The file the description's ``urdf`` names (a ``package://`` URL resolved).

    Raises:
        RobotDescriptionError: an unknown package, or no such file.
    """
    d = description
    url = d.urdf
    if url.startswith("package://"):
        package, _, rest = url[len("package://"):].partition("/")
        paths = package_paths(d)
        if package not in paths:
            hint = (" (pip install 'panther-drake[robots]')" if package == EXAMPLE_ROBOT_DATA
                    else "; add it to packages")
            raise d.error("urdf", f"package {package!r} of {url} is not available{hint}")
        path = Path(paths[package]) / rest
    else:
        path = Path(url)
    if not path.is_file():
        raise d.error("urdf", f"no such file {str(path)!r}")
    return path


def _leg_joint_elements(d: QuadrupedDescription, robot: ET.Element) -> dict[str, ET.Element]:
    joints = {j.get("name"): j for j in robot.findall("joint")}
    out = {}
    for k, name in enumerate(d.joint_names):
        if name not in joints:
            raise d.error(f"joint_names[{k}]", f"no joint {name!r} in the URDF")
        if joints[name].get("type") not in ("revolute", "continuous"):
            raise d.error(f"joint_names[{k}]", f"joint {name!r} is "
                          f"{joints[name].get('type')!r}, not revolute")
        out[name] = joints[name]
    return out


def _transmission_joint(t: ET.Element) -> str | None:
    joint = t.find("joint")
    return None if joint is None else joint.get("name")


def _sub(parent: ET.Element, tag: str, **attrs: str) -> ET.Element:
    return ET.SubElement(parent, tag, attrs)


def _contact(collision: ET.Element, material: ContactMaterial) -> None:
    props = _sub(collision, f"{{{DRAKE_NS}}}proximity_properties")
    for tag, value in (("point_contact_stiffness", material.stiffness),
                       ("hunt_crossley_dissipation", material.dissipation),
                       ("relaxation_time", material.relaxation_time),
                       ("mu_static", material.mu_static),
                       ("mu_dynamic", material.mu_dynamic)):
        _sub(props, f"{{{DRAKE_NS}}}{tag}", value=f"{value:.10g}")


def _collision(link: ET.Element, name: str, shape: str, material: ContactMaterial,
               **attrs: str) -> None:
    col = _sub(link, "collision", name=name)
    _sub(col, "origin", xyz="0 0 0", rpy="0 0 0")
    _sub(_sub(col, "geometry"), shape, **attrs)
    _contact(col, material)


def _welded_to(robot: ET.Element, link: str) -> list[str]:
    """``link`` and the links joined to it by fixed joints (either way), as in the URDF."""
    fixed = [(j.find("parent").get("link"), j.find("child").get("link"))
             for j in robot.findall("joint") if j.get("type") == "fixed"
             and j.find("parent") is not None and j.find("child") is not None]
    group, grew = {link}, True
    while grew:
        grew = False
        for a, b in fixed:
            if (a in group) != (b in group):
                group |= {a, b}
                grew = True
    return sorted(group, key=lambda n: (n != link, n))


def _read_stl(path: Path) -> np.ndarray:
    """The triangles (n, 3, 3) of a binary or ASCII STL file (m, as written)."""
    data = path.read_bytes()
    if len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if len(data) == 84 + 50 * n:
            rows = np.frombuffer(data, dtype=np.dtype([("normal", "<f4", 3),
                                                       ("v", "<f4", (3, 3)),
                                                       ("attr", "<u2")]), count=n, offset=84)
            return rows["v"].astype(float)
    words = data.decode("ascii", errors="replace").split()
    vertices = [[float(w) for w in words[i + 1:i + 4]] for i, w in enumerate(words)
                if w == "vertex"]
    if not vertices or len(vertices) % 3:
        raise ValueError(f"{path}: not an STL file")
    return np.asarray(vertices).reshape(-1, 3, 3)


def stl_to_obj(path: Path) -> Path:
    """An ``.obj`` copy of the STL mesh ``path`` in the temporary directory (named by the
    STL's content), for Drake's Meshcat, which draws ``.obj``, ``.gltf`` and ``.dae``."""
    data = path.read_bytes()
    digest = hashlib.sha1(data).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"panther_drake_mesh_{path.stem}_{digest}.obj"
    if not out.is_file():
        triangles = _read_stl(path)
        vertices, faces = np.unique(triangles.reshape(-1, 3), axis=0, return_inverse=True)
        lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.reshape(-1, 3)]
        tmp = out.with_suffix(f".{digest}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(out)
    return out


def _mesh_file(d: QuadrupedDescription, filename: str) -> Path | None:
    """The file a mesh's (absolute or ``package://``) filename names, if it exists."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        root = package_paths(d).get(package)
        path = Path(root) / rest if root else None
    else:
        path = Path(filename)
    return path if path is not None and path.is_file() else None


def _urdf_mass(robot: ET.Element) -> float:
    total = 0.0
    for mass in robot.iter("mass"):
        total += float(mass.get("value", "0"))
    return total


def mend_urdf(description: QuadrupedDescription, text: str, directory: Path) -> str | None:
    """The URDF ``text`` (of a file in ``directory``) mended for ``description`` (module
    docstring), or ``None`` if it needs nothing.

    Raises:
        RobotDescriptionError: naming the field: a leg joint, foot or base link not in
            the URDF, a leg joint without a transmission (and no ``add_actuators``), a
            collision mesh Drake cannot use (and no ``replace_collisions``), feet with
            no sphere and no ``foot_radius``.
    """
    d = description
    ET.register_namespace("drake", DRAKE_NS)
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as e:
        raise d.error("urdf", f"not valid XML ({e})") from None
    changed = False
    links = {link.get("name"): link for link in robot.findall("link")}
    if d.base_link not in links:
        raise d.error("base_link", f"no link {d.base_link!r} in the URDF")
    for k, name in enumerate(d.foot_links):
        if name not in links:
            raise d.error(f"foot_links[{k}]", f"no link {name!r} in the URDF")
    joints = _leg_joint_elements(d, robot)

    # Relative mesh paths, absolute (the mended copy lives in the temporary directory).
    for mesh in robot.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename and "://" not in filename and not Path(filename).is_absolute():
            mesh.set("filename", str((directory / filename).resolve()))
            changed = True

    # Visual .stl meshes (Meshcat draws .obj, .gltf, .dae), converted to .obj.
    for link in links.values():
        for visual in link.findall("visual"):
            for mesh in visual.iter("mesh"):
                filename = mesh.get("filename", "")
                if Path(filename).suffix.lower() != ".stl":
                    continue
                path = _mesh_file(d, filename)
                if path is not None:
                    mesh.set("filename", str(stl_to_obj(path)))
                    changed = True

    # Collision geometry: usable meshes, or replaced by foot spheres and a body box.
    if d.replace_collisions:
        radius = d.foot_radius
        if radius is None:
            spheres = [s for name in d.foot_links for c in links[name].findall("collision")
                       for s in c.iter("sphere")]
            if len(spheres) != 4 or len({s.get("radius") for s in spheres}) != 1:
                raise d.error("foot_radius", "the URDF's feet have no (equal) sphere "
                              "collision; give foot_radius")
            radius = float(spheres[0].get("radius"))
        box = d.body_box
        if box is None:
            for name in _welded_to(robot, d.base_link):
                sizes = [b.get("size") for c in links[name].findall("collision")
                         for b in c.iter("box")]
                sizes = [np.array(s.split(), dtype=float) for s in sizes if s]
                sizes = [s for s in sizes if np.prod(s) > 1e-6]  # not a marker (Go1's IMU)
                if sizes:
                    box = list(max(sizes, key=np.prod))
                    break
        for link in links.values():
            for c in link.findall("collision"):
                link.remove(c)
        stiffness = d.foot_stiffness or FOOT_STIFFNESS_PER_KG * _urdf_mass(robot)
        foot = ContactMaterial(stiffness, FOOT_CONTACT.dissipation,
                               FOOT_CONTACT.relaxation_time, FOOT_CONTACT.mu_static,
                               FOOT_CONTACT.mu_dynamic)
        for name in d.foot_links:
            _collision(links[name], f"{name}_collision", "sphere", foot,
                       radius=f"{radius:.10g}")
        if box is not None:
            _collision(links[d.base_link], f"{d.base_link}_collision", "box", BODY_CONTACT,
                       size=" ".join(f"{s:.10g}" for s in box))
        changed = True
    else:
        for name, link in links.items():
            for c in link.findall("collision"):
                for mesh in c.iter("mesh"):
                    filename = mesh.get("filename", "")
                    if Path(filename).suffix.lower() not in COLLISION_MESH_FORMATS:
                        raise d.error("replace_collisions", f"link {name!r} collides with "
                                      f"the mesh {Path(filename).name!r}, which Drake "
                                      f"cannot use for collision (only "
                                      f"{', '.join(COLLISION_MESH_FORMATS)}); set "
                                      "replace_collisions: true")

    # Limits the description gives, into the joints' <limit>.
    for field_name, attr in (("effort_limits", "effort"), ("velocity_limits", "velocity")):
        limits = d.limits(field_name)
        if limits is None:
            continue
        for name, value in zip(d.joint_names, limits, strict=True):
            limit = joints[name].find("limit")
            if limit is None:
                limit = _sub(joints[name], "limit")
            limit.set(attr, f"{value:.10g}")
        changed = True
    # Drake drops the transmission of a joint with no positive effort limit.
    for name in d.joint_names:
        limit = joints[name].find("limit")
        effort = float(limit.get("effort", "0")) if limit is not None else 0.0
        if not (np.isfinite(effort) and effort > 0.0):
            raise d.error("effort_limits", f"joint {name!r} has the effort limit {effort:g} "
                          "N m in the URDF; give effort_limits")

    # Transmissions: one per leg joint, in the controllers' order, after the others.
    transmissions = robot.findall("transmission")
    leg = {_transmission_joint(t): t for t in transmissions
           if _transmission_joint(t) in joints}
    order = [_transmission_joint(t) for t in transmissions if _transmission_joint(t) in joints]
    missing = [n for n in d.joint_names if n not in leg]
    if missing and not d.add_actuators:
        raise d.error("add_actuators", f"the URDF declares no transmission for joint "
                      f"{missing[0]!r} ({len(missing)} leg joints without); set "
                      "add_actuators: true")
    if missing or order != list(d.joint_names):
        for t in leg.values():
            robot.remove(t)
        for name in d.joint_names:
            if name in leg:
                robot.append(leg[name])
                continue
            t = _sub(robot, "transmission", name=f"{name}_transmission")
            ET.SubElement(t, "type").text = "transmission_interface/SimpleTransmission"
            j = _sub(t, "joint", name=name)
            ET.SubElement(j, "hardwareInterface").text = "EffortJointInterface"
            a = _sub(t, "actuator", name=f"{name}_motor")
            ET.SubElement(a, "mechanicalReduction").text = "1"
            if joints[name].find("limit") is None:
                _sub(joints[name], "limit")
        changed = True
    rotor = d.limits("rotor_inertia")
    if rotor is not None:
        by_joint = {_transmission_joint(t): t for t in robot.findall("transmission")}
        for name, value in zip(d.joint_names, rotor, strict=True):
            actuator = by_joint[name].find("actuator")
            for tag in ("rotor_inertia", "gear_ratio"):
                for old in actuator.findall(f"{{{DRAKE_NS}}}{tag}"):
                    actuator.remove(old)
            _sub(actuator, f"{{{DRAKE_NS}}}rotor_inertia", value=f"{value:.10g}")
            _sub(actuator, f"{{{DRAKE_NS}}}gear_ratio", value="1")
        changed = True
    return ET.tostring(robot, encoding="unicode") if changed else None


def prepared_urdf(description: QuadrupedDescription) -> str:
    """What the plant parses for ``description``: its ``urdf`` as it is, or the path of
    the mended copy (:func:`mend_urdf`), written once per content."""
    path = urdf_file(description)
    mended = mend_urdf(description, path.read_text(), path.parent)
    if mended is None:
        return description.urdf
    digest = hashlib.sha1(mended.encode()).hexdigest()[:16]
    out = Path(tempfile.gettempdir()) / f"panther_drake_{description.name}_{digest}.urdf"
    if not out.is_file():
        tmp = out.with_suffix(f".{digest}.tmp")
        tmp.write_text(mended)
        tmp.replace(out)
    return str(out)
