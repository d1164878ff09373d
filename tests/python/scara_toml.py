"""The SCARA of the paper (Tables 1-3, docs/MODEL.md §1) as a robot description, the tests' own copy."""

import math

MOTOR = """
[joints.motor]
J = 0.0002
B = 0.001
r = 0.01
K = 750.0
R = 1.6
L = 0.001
Kb = 0.26
Km = 0.26
v_max = 42.0
"""

SCARA_TOML = f"""
name = "SCARA of the paper (Tables 1-3)"
gravity = [0.0, 0.0, -9.81]

[[joints]]
kind = "revolute"
theta = 0.0
d = 0.0
a = 0.6
alpha = 0.0
[joints.link]
mass = 26.14
com = [-0.318, 0.0, 0.0]
inertia = {{ xx = 0.0939, yy = 1.3441, zz = 1.3996, xy = 0.0, xz = 0.0051, yz = 0.0 }}
{MOTOR}
[[joints]]
kind = "revolute"
theta = 0.0
d = 0.0
a = 0.4
alpha = {math.pi!r}
[joints.link]
mass = 19.1
com = [-0.274, 0.0, 0.0]
inertia = {{ xx = 0.1947, yy = 0.6156, zz = 0.5144, xy = 0.0001, xz = -0.0187, yz = 0.0001 }}
{MOTOR}
[[joints]]
kind = "prismatic"
theta = 0.0
d = 0.0
a = 0.0
alpha = 0.0
[joints.link]
mass = 2.35
com = [0.0, 0.0, -0.298]
inertia = {{ xx = 0.0695, yy = 0.0695, zz = 0.0002, xy = 0.0, xz = 0.0, yz = 0.0 }}
{MOTOR}
[[joints]]
kind = "revolute"
theta = 0.0
d = 0.08
a = 0.0
alpha = 0.0
[joints.link]
mass = 0.38
com = [0.0, 0.0, -0.039]
inertia = {{ xx = 0.0002, yy = 0.0002, zz = 4.3e-5, xy = 0.0, xz = 0.0, yz = 0.0 }}
{MOTOR}
"""
