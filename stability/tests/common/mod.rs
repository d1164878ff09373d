//! What the integration tests share.

/// A revolute joint about the vertical z0 axis with its centre of mass on the axis: D = Izz,
/// no gravity torque, no coupling. Motor of the paper's Table 3.
pub const ONE_JOINT: &str = r#"
name = "one decoupled joint"
gravity = [0.0, 0.0, -9.81]
[[joints]]
kind = "revolute"
theta = 0.0
d = 0.0
a = 0.0
alpha = 0.0
[joints.link]
mass = 1.0
com = [0.0, 0.0, 0.0]
inertia = { xx = 0.025, yy = 0.025, zz = 0.05, xy = 0.0, xz = 0.0, yz = 0.0 }  # a disc: Ixx + Iyy = Izz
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
"#;
