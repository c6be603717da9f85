#!/usr/bin/env python3
"""Writes a mesh-less MuJoCo model of the FR3 for franka-sim, from the FR3 URDF franka-sim ships.

franka-sim's default model is downloaded on first use, which fails on a machine without that
download. Its own URDF (franka_sim/models/fr3.urdf) carries the FR3's kinematics, inertials and
joint limits; only the meshes are missing. So this drops every <visual> and <collision>
element, tells MuJoCo's URDF compiler to keep each link a body of its own (franka-sim looks
the links up by name) and to balance inertias it would reject, adds armature to each joint, and
saves the compiled model as MJCF.

The armature (reflected rotor inertia, which the real drives have) keeps franka-sim's joint
servo stable: it applies its damping (up to 450 N m s/rad) explicitly at the 1 ms step, which
needs an inertia above damping x step / 2 in every mode of motion. At franka-sim's start pose
(joint 2 at 0) joints 1 and 3 are coaxial, and their counter-rotation moves only links 1 and 2;
with 0.1 kg m^2 that mode chattered at +-0.37 rad/s, with 0.3 it is still.

Usage: franka-sim-mjcf.py OUT.xml   (run with the python of franka-sim's venv)
"""

import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import franka_sim

ARMATURE = 0.3


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: franka-sim-mjcf.py OUT.xml", file=sys.stderr)
        return 2
    out = Path(sys.argv[1])
    urdf = Path(franka_sim.__file__).parent / "models" / "fr3.urdf"
    tree = ET.parse(urdf)
    robot = tree.getroot()
    for link in robot.iter("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
    compiler = ET.SubElement(ET.SubElement(robot, "mujoco"), "compiler")
    compiler.set("discardvisual", "true")
    compiler.set("fusestatic", "false")
    compiler.set("balanceinertia", "true")
    with tempfile.TemporaryDirectory() as tmp:
        stripped = Path(tmp) / "fr3.urdf"
        tree.write(stripped)
        spec = mujoco.MjSpec.from_file(str(stripped))
    for joint in spec.joints:
        if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
            joint.armature = ARMATURE
    model = spec.compile()
    # A model that does not compile, or lost a joint, would fail later inside the server
    # with a less clear message.
    hinges = [model.joint(i).name for i in range(model.njnt)]
    missing = [f"joint{i}" for i in range(1, 8) if f"joint{i}" not in hinges]
    if missing:
        print(f"the FR3 model lacks {', '.join(missing)}", file=sys.stderr)
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(spec.to_xml())
    print(f"wrote {out} ({model.nbody} bodies, {model.njnt} joints)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
