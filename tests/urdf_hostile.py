"""Hostile URDFs, each with the error code and the place the refusal must name: entities and
DTDs (a billion laughs, an external entity naming a local file), 10⁴ joints, a deep tree, a
floating joint, a loop, broken XML, a zero axis, a missing link, a bad origin. Shared by
tests/test_urdf.py and tests/test_hostile_input.py."""

from __future__ import annotations

LAUGHS = ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;">'
          '<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]><robot name="&lol3;"><link name="a"/></robot>')
EXTERNAL = '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="x"><link name="&x;"/></robot>'


def _chain(n: int) -> str:
    links = "".join(f'<link name="l{k}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
                    for k in range(n + 1))
    joints = "".join(f'<joint name="j{k}" type="revolute"><parent link="l{k}"/><child link="l{k + 1}"/><axis xyz="0 0 1"/></joint>'
                     for k in range(n))
    return f"<robot name='c'>{links}{joints}</robot>"


#: (source, code, where)
HOSTILE_URDFS = [
        (LAUGHS, "bad_urdf", "robot"),
        (EXTERNAL, "bad_urdf", "robot"),
        (_chain(10_000), "too_large", ""),  # refused by the body limit before anything is parsed
        (_chain(80), "too_large", "robot"),
        ("<robot name='f'><link name='a'/><link name='b'/><joint name='j' type='floating'><parent link='a'/><child link='b'/></joint></robot>",
         "unsupported_joint", "robot/joint[1]/@type"),
        ("<robot name='l'><link name='a'/><link name='b'/><link name='c'/>"
         "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/></joint>"
         "<joint name='j2' type='revolute'><parent link='c'/><child link='b'/></joint></robot>", "unsupported_joint", "robot/joint[2]"),
        ("<robot name='x'><link name='a'>", "bad_urdf", "robot"),
        ("<model/>", "bad_urdf", "robot"),
        ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<axis xyz='0 0 0'/></joint></robot>", "bad_urdf", "robot/joint[1]/axis"),
        ("<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/><child link='zz'/></joint></robot>",
         "bad_urdf", "robot/joint[1]"),
        ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
         "<origin xyz='1 2'/></joint></robot>", "bad_urdf", "robot/joint[1]/origin/@xyz"),
    ]

HOSTILE_IDS = ["billion-laughs", "external-entity", "10k-joints", "deep-tree", "floating", "loop", "not-xml", "not-robot",
         "zero-axis", "missing-link", "bad-origin"]
