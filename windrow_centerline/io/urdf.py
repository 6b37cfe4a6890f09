"""Static extrinsics from a URDF: parse the joint tree and compose link-to-link transforms.

Fixed joints give their origin; other joint types are taken at their zero
position (their origin alone), which is what a static sensor rig needs. Real
rig files are not clean, so problems that leave part of the tree usable (a link
with two parents, a cycle, a joint repeated) become warnings, and only frames
whose chain passes through such a link refuse to resolve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import difflib
import math
from pathlib import Path
import re
import xml.etree.ElementTree as ET

from windrow_centerline.errors import UrdfError
from windrow_centerline.geometry import RigidTransform, rpy_from_rotation


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: RigidTransform


@dataclass
class UrdfTree:
    """The links and joints of one URDF, and what was wrong with it."""

    source: str
    links: frozenset[str]
    parent_joint: dict[str, Joint]
    ambiguous: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def frames(self) -> list[str]:
        return sorted(self.links)

    def has_frame(self, frame: str) -> bool:
        return frame in self.links

    def _check_frame(self, frame: str) -> None:
        if frame in self.links:
            return
        close = difflib.get_close_matches(frame, self.links, n=3)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ''
        msg = f"frame '{frame}' is not in the URDF {self.source}{hint}"
        raise UrdfError(msg)

    def _to_root(self, frame: str) -> tuple[str, RigidTransform]:
        """The root of ``frame``'s chain and T_root_frame."""
        self._check_frame(frame)
        transform = RigidTransform.identity()
        link = frame
        seen = {link}
        while True:
            if link in self.ambiguous:
                msg = f"frame '{frame}' cannot be resolved in {self.source}: {self.ambiguous[link]}"
                raise UrdfError(msg)
            joint = self.parent_joint.get(link)
            if joint is None:
                return link, transform
            transform = joint.origin @ transform
            link = joint.parent
            if link in seen:
                msg = f"frame '{frame}' cannot be resolved in {self.source}: joints form a cycle at '{link}'"
                raise UrdfError(msg)
            seen.add(link)

    def transform(self, target: str, source: str) -> RigidTransform:
        """T_target_source: maps points given in ``source`` into ``target``."""
        source_root, root_from_source = self._to_root(source)
        target_root, root_from_target = self._to_root(target)
        if source_root != target_root:
            msg = (
                f"no path from '{source}' to '{target}' in {self.source}: their trees have "
                f"roots '{source_root}' and '{target_root}'"
            )
            raise UrdfError(msg)
        return root_from_target.inverse() @ root_from_source


def _floats(text: str | None, what: str) -> tuple[float, float, float]:
    if text is None:
        return (0.0, 0.0, 0.0)
    parts = text.split()
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as err:
        msg = f'{what} must be three numbers, got {text!r}'
        raise UrdfError(msg) from err
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        msg = f'{what} must be three finite numbers, got {text!r}'
        raise UrdfError(msg)
    return values[0], values[1], values[2]


def _joint(element: ET.Element, index: int, source: str) -> Joint:
    name = element.get('name')
    label = f"joint '{name}'" if name else f'joint #{index + 1}'
    where = f'{source}: {label}'
    if not name:
        msg = f'{where} has no name'
        raise UrdfError(msg)
    links = {}
    for tag in ('parent', 'child'):
        node = element.find(tag)
        link = node.get('link') if node is not None else None
        if not link:
            msg = f'{where} has no <{tag} link="...">'
            raise UrdfError(msg)
        links[tag] = link
    origin = element.find('origin')
    xyz = _floats(origin.get('xyz') if origin is not None else None, f'{where} origin xyz')
    rpy = _floats(origin.get('rpy') if origin is not None else None, f'{where} origin rpy')
    return Joint(name, element.get('type', 'fixed'), links['parent'], links['child'],
                 RigidTransform.from_xyz_rpy(xyz, rpy))


def parse_urdf(text: str, source: str = '<robot_description>') -> UrdfTree:
    """Parse URDF XML text. Raises UrdfError for what makes the file unusable."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        msg = f'{source} is not well-formed XML: {err}'
        raise UrdfError(msg) from err
    if root.tag != 'robot':
        msg = f'{source} is not a URDF: root element is <{root.tag}>, not <robot>'
        raise UrdfError(msg)
    warnings: list[str] = []
    links = {name for link in root.findall('link') if (name := link.get('name'))}
    joints = [_joint(element, i, source) for i, element in enumerate(root.findall('joint'))]
    names_seen: set[str] = set()
    parent_joint: dict[str, Joint] = {}
    ambiguous: dict[str, str] = {}
    for joint in joints:
        if joint.name in names_seen:
            warnings.append(f"{source}: joint '{joint.name}' is defined more than once")
        names_seen.add(joint.name)
        # Links named only by joints still count as frames, as robot_state_publisher treats them.
        links.update((joint.parent, joint.child))
        earlier = parent_joint.get(joint.child)
        if earlier is not None and joint.child not in ambiguous:
            why = (
                f"link '{joint.child}' has two parents: joint '{earlier.name}' "
                f"(from '{earlier.parent}') and joint '{joint.name}' (from '{joint.parent}')"
            )
            ambiguous[joint.child] = why
            warnings.append(f'{source}: {why}; frames below it are not resolved')
        parent_joint.setdefault(joint.child, joint)
    tree = UrdfTree(source, frozenset(links), parent_joint, ambiguous, warnings)
    for link in sorted(links):
        try:
            tree._to_root(link)
        except UrdfError as err:
            if 'cycle' in str(err) and link not in ambiguous:
                ambiguous[link] = 'its joints form a cycle'
                warnings.append(f"{source}: link '{link}' is in a cycle of joints; not resolved")
    return tree


def load_urdf(path: str | Path) -> UrdfTree:
    """Read and parse a URDF file."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        msg = f'cannot read URDF file {path}: {err.strerror or err}'
        raise UrdfError(msg) from err
    except UnicodeDecodeError as err:
        msg = f'URDF file {path} is not UTF-8 text: {err}'
        raise UrdfError(msg) from err
    return parse_urdf(text, str(path))


_COMMENT = re.compile(r'<!--.*?-->', re.DOTALL)


def origin_values(origin: RigidTransform) -> tuple[str, str]:
    """A joint origin's xyz and rpy attribute values, to a micrometre and a microradian."""
    return (' '.join(f'{v:.6f}' for v in origin.translation),
            ' '.join(f'{v:.6f}' for v in rpy_from_rotation(origin.rotation)))


def origin_element(origin: RigidTransform) -> str:
    xyz, rpy = origin_values(origin)
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def with_joint_origin(text: str, joint: str, origin: RigidTransform, source: str = '<URDF>') -> str:
    """``text`` with joint ``joint``'s <origin> set to ``origin`` and every other byte kept (its
    xyz and rpy attributes rewritten in place, or an <origin/> added after the joint's start tag).
    Raises UrdfError when the joint is not there, or is there more than once."""
    visible = _COMMENT.sub(lambda m: ' ' * len(m.group()), text)  # commented-out joints and origins do not count
    starts = [m for m in re.finditer(r'<joint\b[^>]*>', visible)
              if re.search(r'\bname\s*=\s*(["\'])' + re.escape(joint) + r'\1', m.group())]
    if len(starts) != 1:
        msg = (f"joint '{joint}' is not in {source}" if not starts
               else f"joint '{joint}' is defined {len(starts)} times in {source}: which to correct is unclear")
        raise UrdfError(msg)
    start = starts[0]
    end = visible.find('</joint>', start.end())
    if start.group().endswith('/>') or end < 0:
        msg = f"joint '{joint}' in {source} has no body to hold an <origin>"
        raise UrdfError(msg)
    xyz, rpy = origin_values(origin)
    found = re.search(r'<origin\b[^>]*>', visible[start.end():end])
    if found is None:
        at = start.end()
        return f'{text[:at]}{origin_element(origin)}{text[at:]}'
    tag_start, tag_end = start.end() + found.start(), start.end() + found.end()
    tag = text[tag_start:tag_end]
    for name, value in (('xyz', xyz), ('rpy', rpy)):
        attribute = re.compile(r'\b' + name + r'\s*=\s*(["\'])[^"\']*\1')
        if attribute.search(tag):
            tag = attribute.sub(lambda m, v=value, n=name: f'{n}={m.group(1)}{v}{m.group(1)}', tag,  # type: ignore[misc]
                                count=1)
        else:
            tag = re.sub(r'\s*/?>$', lambda m, v=value, n=name: f' {n}="{v}"{m.group()}', tag,  # type: ignore[misc]
                         count=1)
    return text[:tag_start] + tag + text[tag_end:]
