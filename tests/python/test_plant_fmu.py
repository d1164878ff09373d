"""The Plant FMU (docs/MODEL.md §1, §7) against the independent Pinocchio reference (oracles.refdyn) and
against scipy's solve_ivp on the reference's state derivative.

FMUs: the SCARA plant is $FJR_FMU_DIR/Plant.fmu (rebuilt into a tmp dir if that is missing or
built for another robot); the Puma 560 and the 12-joint chain are built once per session with
build-fmu --robot (tests/python/plant_fixtures.py; skipped if cargo is not available).

Error measures (used throughout):
- ddq, component-wise: rel_i = |ddq_i - ref_i| / max(|ref_i|, 1e-12 s), with s the largest of
  ||D^-1 tau_s||, ||D^-1 C q'||, ||D^-1 g|| (inf-norms): the size of the terms ddq is assembled
  from. The floor only matters for a component that cancels to (nearly) zero, where a purely
  relative measure would be meaningless (its rounding error is of order eps s, not eps |ref_i|).
- states, block-wise: err_b = ||x_b - X_b||_inf / ||X_b||_inf for each of the five blocks
  q, dq, theta_m, dtheta_m, i_a (over all compared times), i.e. relative to the size of the
  quantity; the reported error is the largest over the blocks.

The largest differences seen are printed and written to target/plant-dynamics-check.md.
"""

from __future__ import annotations

import copy
import math
import re
import time
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from oracles.refdyn import RigidBodyReference
from fjrobot.robot import FMI_SYMBOLS, RobotDescriptionError, load_robot, parameter_minima, parse_robot
from plant_fixtures import (  # noqa: F401  (fixtures)
    CHAIN12_TOML,
    PUMA_TOML,
    REPO,
    SCARA_TOML,
    PlantFmu,
    chain12_plant,
    puma_plant,
    run_build_fmu,
    scara_plant,
)

SEED = 560_2024
BLOCKS = ("q", "dq", "theta_m", "dtheta_m", "i_a")
OUTPUTS = BLOCKS + ("tau_s", "ddq")
DDQ_RTOL = 1e-9
STATE_RTOL = 1e-7
REPORT = REPO / "target" / "plant-dynamics-check.md"

# Largest differences seen, by check (written to REPORT at the end of the module).
FINDINGS: dict[str, dict] = {}


def record(check: str, **values) -> None:
    FINDINGS[check] = values
    print(f"[plant-dynamics-check] {check}: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items()))


def _fmt(v) -> str:
    return f"{v:.3e}" if isinstance(v, float) else str(v)


_ROW = re.compile(r"^\| (?P<check>[^|]+) \| (?P<when>[^|]+) \| (?P<values>.*) \|$")


@pytest.fixture(scope="module", autouse=True)
def _write_report():
    """Writes FINDINGS to REPORT. Rows of checks that did not run this time (a -k selection) are
    kept from the previous file, with their own time stamps."""
    yield
    if not FINDINGS:
        return
    rows = {}
    if REPORT.is_file():
        for line in REPORT.read_text().splitlines():
            m = _ROW.match(line)
            if m and m["check"] != "check" and not m["check"].startswith("---"):
                rows[m["check"]] = (m["when"], m["values"])
    now = time.strftime("%Y-%m-%d %H:%M:%S")
    for check, values in FINDINGS.items():
        rows[check] = (now, "; ".join(f"{k} = {_fmt(v)}" for k, v in values.items()))
    lines = [
        "# Plant FMU vs the Pinocchio reference: largest differences",
        "",
        "Written by tests/python/test_plant_fmu.py (each row when its check last ran).",
        "ddq: component-wise relative difference |Δ| / max(|ref|, 1e-12·s), s = size of the terms of "
        "D⁻¹(τs − Cq' − g). States: block-wise ‖Δ‖∞ / ‖ref‖∞ over the blocks q, dq, θm, θm', Ia "
        "(reference: solve_ivp on refdyn.state_derivative, rtol 1e-12/1e-13).",
        "",
        "| check | when | values |",
        "|---|---|---|",
    ]
    lines += [f"| {check} | {when} | {values} |" for check, (when, values) in rows.items()]
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text("\n".join(lines) + "\n")


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------


def revolute(robot) -> np.ndarray:
    return np.array([j.revolute for j in robot.joints])


def random_state(robot, rng) -> dict[str, np.ndarray]:
    """A state in the working range: revolute q in [-pi, pi], prismatic q in [-0.05, 0.35] m (the
    SCARA's joint 3 travels 0..0.1 pi m); spring deflections up to 0.02 rad / 0.05 m (the SCARA's
    joint 3 hangs 0.036 m deflected under gravity); rotors near the gear-scaled link speed."""
    n, rev = robot.n, revolute(robot)
    r = robot.motor_param("r")
    q = np.where(rev, rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.05, 0.35, n))
    dq = np.where(rev, rng.uniform(-2.0, 2.0, n), rng.uniform(-0.5, 0.5, n))
    deflection = np.where(rev, 0.02, 0.05) * rng.uniform(-1.0, 1.0, n)
    return {
        "q0": q,
        "dq0": dq,
        "theta_m0": (q + deflection) / r,
        "dtheta_m0": dq / r + rng.uniform(-5.0, 5.0, n),
        "i_a0": rng.uniform(-2.0, 2.0, n),
    }


def state_vector(s: dict) -> np.ndarray:
    return np.concatenate([s["q0"], s["dq0"], s["theta_m0"], s["dtheta_m0"], s["i_a0"]])


def ddq_scale(ref: RigidBodyReference, q, dq, theta_m) -> float:
    D = ref.mass_matrix(q)
    terms = (ref.spring_torque(q, theta_m), ref.coriolis(q, dq), ref.gravity(q))
    return max(np.abs(np.linalg.solve(D, t)).max() for t in terms)


def ddq_rel(got, want, scale) -> np.ndarray:
    return np.abs(got - want) / np.maximum(np.abs(want), 1e-12 * scale)


def block_errors(x: np.ndarray, X: np.ndarray, n: int) -> np.ndarray:
    """Block-wise relative errors (q, dq, theta_m, dtheta_m, i_a) of x against X (last axis 5n)."""
    out = []
    for b in range(5):
        d = np.abs(x[..., b * n : (b + 1) * n] - X[..., b * n : (b + 1) * n]).max()
        out.append(d / np.abs(X[..., b * n : (b + 1) * n]).max())
    return np.array(out)


def reference_jacobian(ref: RigidBodyReference):
    """d(state_derivative)/dx from Pinocchio's analytical ABA derivatives (for Radau)."""
    n = ref.n
    K, r = ref.K, ref.r

    def jac(_t, x):
        q, dq, th = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
        pin.computeABADerivatives(ref.model, ref.data, q, dq, ref.spring_torque(q, th))
        Minv = np.triu(ref.data.Minv) + np.triu(ref.data.Minv, 1).T
        J = np.zeros((5 * n, 5 * n))
        rows = [slice(k * n, (k + 1) * n) for k in range(5)]
        Q, DQ, TH, DTH, IA = rows
        J[Q, DQ] = np.eye(n)
        J[DQ, Q] = ref.data.ddq_dq - Minv * K  # tau_s depends on q: dtau/dq = -K
        J[DQ, DQ] = ref.data.ddq_dv
        J[DQ, TH] = Minv * (K * r)
        J[TH, DTH] = np.eye(n)
        J[DTH, Q] = np.diag(r * K / ref.J)
        J[DTH, TH] = np.diag(-r * r * K / ref.J)
        J[DTH, DTH] = np.diag(-ref.B / ref.J)
        J[DTH, IA] = np.diag(ref.Km / ref.J)
        J[IA, DTH] = np.diag(-ref.Kb / ref.L)
        J[IA, IA] = np.diag(-ref.R / ref.L)
        return J

    return jac


def integrate(ref, x0, v, phi, t_end, t_eval=None, method="DOP853"):
    """The reference trajectory: solve_ivp on refdyn.state_derivative, rtol 1e-12 (1e-13 for the
    explicit DOP853, which is cheap), atol 1e-12 of each block's size."""
    n = ref.n
    size = np.array([max(np.abs(x0[b * n : (b + 1) * n]).max(), 1e-3) for b in range(5)])
    atol = 1e-12 * np.repeat(size, n)
    kw = dict(jac=reference_jacobian(ref)) if method == "Radau" else {}
    sol = solve_ivp(
        lambda _t, x: ref.state_derivative(x, v, phi),
        (0.0, t_end),
        x0,
        method=method,
        rtol=1e-12 if method == "Radau" else 1e-13,
        atol=atol,
        t_eval=t_eval,
        **kw,
    )
    assert sol.success, sol.message
    return sol


# -- robot descriptions as TOML documents, edited by FMI parameter name -----------------------

_NAME = re.compile(r"^(\w+)\[(\d+)(?:,(\d+))?\]$")
_JOINT_PATH = {symbol: path for symbol, path in FMI_SYMBOLS.items() if symbol != "com"}


def toml_doc(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def _slot(doc: dict, name: str):
    m = _NAME.match(name)
    assert m, name
    base, i, k = m.group(1), int(m.group(2)), m.group(3)
    if base == "g":
        return doc["gravity"], i - 1
    joint = doc["joints"][i - 1]
    if base == "com":
        return joint["link"]["com"], int(k) - 1
    *parents, leaf = _JOINT_PATH[base]
    t = joint
    for p in parents:
        t = t[p]
    return t, leaf


def doc_get(doc: dict, name: str) -> float:
    t, key = _slot(doc, name)
    return float(t[key])


def doc_set(doc: dict, name: str, value: float) -> None:
    t, key = _slot(doc, name)
    t[key] = float(value)


def parameter_names(n: int) -> list[str]:
    names = []
    for i in range(1, n + 1):
        names += [f"{b}[{i}]" for b in _JOINT_PATH]
        names += [f"com[{i},{k}]" for k in (1, 2, 3)]
    return names + ["g[1]", "g[2]", "g[3]"]


def _rigid_body(inertia: dict) -> bool:
    """PSD with principal moments I1 + I2 >= I3 (as the plant checks, relative tolerance 1e-9)."""
    I = np.array(
        [
            [inertia["xx"], inertia["xy"], inertia["xz"]],
            [inertia["xy"], inertia["yy"], inertia["yz"]],
            [inertia["xz"], inertia["yz"], inertia["zz"]],
        ]
    )
    p = np.sort(np.linalg.eigvalsh(I))
    tol = 1e-6 * np.abs(I).max()
    return p[0] >= tol and p[0] + p[1] >= p[2] + tol


def perturbed(doc: dict, name: str) -> float:
    """A changed, still valid, value for parameter `name` (inertia products within PSD)."""
    base = _NAME.match(name).group(1)
    x = doc_get(doc, name)
    if base in ("m",):
        return 1.3 * x + 0.1
    if base.startswith("I_"):
        # The plant refuses tensors no rigid body has (not PSD, or principal moments breaking
        # the triangle inequality): shrink the change until the edited tensor is physical.
        a, b = base[2], base[3]
        i = int(_NAME.match(name).group(2))
        inertia = doc["joints"][i - 1]["link"]["inertia"]
        step = 0.3 * x + 1e-4 if a == b else 0.2 * math.sqrt(inertia[a + a] * inertia[b + b])
        for scale in (sign * 0.5**k for k in range(16) for sign in (1.0, -1.0)):
            edited = {**inertia, base[2:]: x + scale * step}
            if _rigid_body(edited):
                return x + scale * step
        raise AssertionError(f"no physical perturbation of {name}")
    if base == "com":
        return x + 0.03
    if base in ("dh_theta", "dh_alpha"):
        return x + 0.2
    if base in ("dh_d", "dh_a"):
        return x + 0.05
    if base == "K":
        return 0.7 * x
    if base == "r":
        return 1.5 * x
    if base == "g":
        return x + 0.5
    return 1.25 * x + 0.01  # motor constants


# ---------------------------------------------------------------------------------------------
# 0. the FMU's parameters start at the description it was built from
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["scara", "puma", "chain12"])
def test_parameter_start_values_are_the_description(which, request):
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    doc = toml_doc({"scara": SCARA_TOML, "puma": PUMA_TOML, "chain12": CHAIN12_TOML}[which])
    wrong = []
    for name in parameter_names(plant.n):
        assert name in plant.vars, f"parameter {name} missing from the model description"
        var = plant.vars[name]
        assert var.causality == "parameter", name
        if float(var.start) != doc_get(doc, name):
            wrong.append((name, var.start, doc_get(doc, name)))
    assert not wrong, f"start values differ from the description (name, start, toml): {wrong}"
    for i in range(1, plant.n + 1):
        for b in ("q0", "dq0", "theta_m0", "dtheta_m0", "i_a0", "phi"):
            assert float(plant.start(f"{b}[{i}]")) == 0.0
    assert plant.start("start_at_equilibrium") in (False, "false")
    # v starts at the holding voltage R r g(0)/Km of q0 = 0 (docs/MODEL.md §1.3), from the
    # independent rigid-body reference
    ref = RigidBodyReference(plant.robot)
    v_hold = ref.R * ref.r * ref.gravity(np.zeros(plant.n)) / ref.Km
    starts = np.array([float(plant.start(f"v[{i}]")) for i in range(1, plant.n + 1)])
    np.testing.assert_allclose(starts, v_hold, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# 1. ddq and tau_s at t = 0 from random states, SCARA and Puma 560
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which,states", [("scara", 25), ("puma", 25)])
def test_ddq_matches_pinocchio_at_random_states(which, states, request):
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    robot = plant.robot
    ref = RigidBodyReference(robot)
    rng = np.random.default_rng(SEED + states + robot.n)
    worst_rel, worst_abs, worst_at, largest = 0.0, 0.0, None, 0.0
    for k in range(states):
        s = random_state(robot, rng)
        with plant.instance(s) as inst:
            out = {b: inst.get(b) for b in OUTPUTS}
        # The outputs at t = 0 are the initial state, bit for bit.
        for b in BLOCKS:
            np.testing.assert_array_equal(out[b], s[f"{b}0"], err_msg=f"{b} at t = 0, state {k}")
        q, dq, th = s["q0"], s["dq0"], s["theta_m0"]
        # tau_s = K (r theta_m - q): the same three IEEE operations in the same order.
        np.testing.assert_array_equal(out["tau_s"], ref.K * (ref.r * th - q), err_msg=f"tau_s, state {k}")
        want = ref.flexible_ddq(q, dq, th)
        rel = ddq_rel(out["ddq"], want, ddq_scale(ref, q, dq, th))
        if rel.max() > worst_rel:
            worst_rel, worst_at = float(rel.max()), (k, int(rel.argmax()) + 1)
        worst_abs = max(worst_abs, float(np.abs(out["ddq"] - want).max()))
        largest = max(largest, float(np.abs(want).max()))
        assert rel.max() <= DDQ_RTOL, (
            f"{robot.name}: ddq differs from Pinocchio at state {k}: q={q.tolist()}, dq={dq.tolist()}, "
            f"theta_m={th.tolist()}: FMU {out['ddq'].tolist()} vs reference {want.tolist()} (rel {rel.tolist()})"
        )
    record(
        f"ddq vs Pinocchio, {robot.n}-joint {which} ({states} random states)",
        max_rel=worst_rel,
        max_abs=worst_abs,
        largest_ddq=largest,
        at_state_joint=worst_at,
    )


# ---------------------------------------------------------------------------------------------
# 2. every rigid-body parameter, K, r and gravity take effect
# ---------------------------------------------------------------------------------------------


def _check_params(plant: PlantFmu, doc: dict, changes: dict, rng, states=2) -> tuple[float, float]:
    """Sets `changes` through FMI, compares ddq with Pinocchio on the edited description.
    Returns (largest rel. error vs the edited reference, largest rel. change of the reference),
    both in the component-wise measure of the module docstring."""
    edited = copy.deepcopy(doc)
    for name, value in changes.items():
        doc_set(edited, name, value)
    ref0 = RigidBodyReference(parse_robot(doc))
    ref = RigidBodyReference(parse_robot(edited))
    err = effect = 0.0
    for _ in range(states):
        s = random_state(plant.robot, rng)
        with plant.instance({**s, **changes}) as inst:
            ddq, tau_s = inst.get("ddq"), inst.get("tau_s")
        q, dq, th = s["q0"], s["dq0"], s["theta_m0"]
        np.testing.assert_array_equal(tau_s, ref.K * (ref.r * th - q), err_msg=f"tau_s with {changes}")
        scale = ddq_scale(ref, q, dq, th)
        want = ref.flexible_ddq(q, dq, th)
        err = max(err, float(ddq_rel(ddq, want, scale).max()))
        effect = max(effect, float(ddq_rel(want, ref0.flexible_ddq(q, dq, th), scale).max()))
    return err, effect


def test_parameters_take_effect_m2_K1_g3(scara_plant):
    doc = toml_doc(SCARA_TOML)
    rng = np.random.default_rng(SEED + 2)
    changes = {"m[2]": 25.0, "K[1]": 400.0, "g[3]": -7.5}
    err, effect = _check_params(scara_plant, doc, changes, rng, states=5)
    record("parameters m[2], K[1], g[3] changed through FMI (SCARA)", max_rel=err, ref_change=effect)
    assert effect > 1e-3, "the changes should change ddq"
    assert err <= DDQ_RTOL, f"ddq with {changes} differs from Pinocchio on the edited description: rel {err}"


MOTOR_ONLY = re.compile(r"^(J|B|R|L|Kb|Km|v_max)\[\d+\]$")


@pytest.mark.parametrize("which", ["scara", "puma"])
def test_every_parameter_takes_effect(which, request):
    """Each rigid-body parameter, K, r and gravity alone, on a description with tilted gravity:
    ddq from the FMU equals Pinocchio's on the edited description. Many parameters cannot change
    ddq on a given robot (the SCARA's links turn about vertical axes only, so only their I_zz
    shows; translating along a joint axis changes nothing; the motor constants do not enter eq.
    (1)); test_every_parameter_is_read and test_one_step_with_changed_motor_parameters cover
    those."""
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    doc = toml_doc(SCARA_TOML if which == "scara" else PUMA_TOML)
    tilt = {"g[1]": 1.7, "g[2]": -1.1, "g[3]": -9.6}
    for name, value in tilt.items():
        doc_set(doc, name, value)
    rng = np.random.default_rng(SEED + 3)
    names = [p for p in parameter_names(plant.n) if not MOTOR_ONLY.match(p)]
    failures, effective, worst = [], 0, 0.0
    for name in names:
        new = perturbed(doc, name)
        err, effect = _check_params(plant, doc, {**tilt, name: new}, rng)
        worst = max(worst, err)
        effective += effect > 1e-6
        if err > DDQ_RTOL:
            failures.append(f"{name}: {doc_get(doc, name)} -> {new}: rel {err:.2e}")
    record(f"each parameter alone through FMI, {which}", max_rel=worst, parameters=len(names),
           changing_ddq=effective)
    assert not failures, "ddq differs from Pinocchio on the edited description:\n" + "\n".join(failures)
    assert effective >= len(names) // 3


# The inertia products have no bounds of their own: the tensor they form is checked at
# initialization. A value far outside PSD must be refused naming the tensor and the variable.
_PRODUCTS = re.compile(r"^I_(xy|xz|yz)\[(\d+)\]$")


@pytest.mark.parametrize("which", ["scara", "puma"])
def test_every_parameter_is_read(which, request):
    """Every parameter's rule is declared as `min` in the model description, and a value below
    it is refused naming the FMI variable; every magnitude bound (docs/MODEL.md §7.1) is declared
    as `max` (and `min = -max` where no rule bounds from below), and a value beyond it is refused
    naming the variable; the inertia products, which only a whole tensor can judge, reach the
    robot description the plant is built from and are refused there, naming the variable and
    the tensor."""
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    minima = parameter_minima(plant.path)
    rules = {name: low for name, low in minima.items() if low >= 0.0}
    table = set(parameter_names(plant.n))
    maxima = {name: float(v.max) for name, v in plant.vars.items()
              if name in table and v.max is not None and float(v.max) < 1.7e308}
    first = lambda names: {m.group(1) for name in names if (m := _NAME.match(name)) and int(m.group(2)) == 1}  # noqa: E731
    assert first(rules) == {"m", "I_xx", "I_yy", "I_zz", "J", "B", "r", "K", "R", "L", "Kb", "Km", "v_max"}
    assert first(maxima) == {"dh_a", "dh_d", "m", "com", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz", "J", "B",
                             "r", "K", "R", "L", "Kb", "Km", "v_max"}
    for name, high in maxima.items():
        assert name in rules or minima.get(name) == -high, name
    problems, probed = [], 0
    for name in parameter_names(plant.n):
        probes = []
        if name in rules:
            probes.append(((-1.0 if rules[name] == 0.0 else 0.0), [name]))
        if name in maxima:
            probes.append((2.0 * maxima[name], [name]))
        if m := _PRODUCTS.match(name):
            probes.append((10.0, [name, f"joint {m.group(2)} link.inertia"]))
        for value, expect in probes:
            probed += 1
            try:
                plant.instance({name: value}).close()
            except FMICallException as exc:
                text = " ".join(msg[2] for msg in exc.fmu_messages)
                if not all(e in text for e in expect):
                    problems.append(f"{name} = {value}: message does not name {expect}: {text!r}")
            else:
                problems.append(f"{name} = {value} accepted")
    assert probed == (13 + 21 + 3) * plant.n
    assert not problems, "\n".join(problems)


# ---------------------------------------------------------------------------------------------
# 3. equilibrium start
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "which,q0",
    [("scara", [0.7, -1.2, 0.15, 2.1]), ("puma", [0.4, -0.6, 0.9, 0.3, -0.7, 1.1])],
)
def test_equilibrium_start_stays_at_rest(which, q0, request):
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    ref = RigidBodyReference(plant.robot)
    n = plant.n
    q0 = np.array(q0)
    g = ref.gravity(q0)
    assert np.abs(g).max() > 1.0, "the pose should load the joints"
    # Independent of the FMU and of refdyn.equilibrium_state: docs/MODEL.md §1.
    theta_m0 = (q0 + g / ref.K) / ref.r
    i_a0 = ref.r * g / ref.Km
    v_hold = ref.R * i_a0
    garbage = {b: np.full(n, 0.5) for b in ("dq0", "theta_m0", "dtheta_m0", "i_a0")}  # must be ignored
    with plant.instance({"q0": q0, **garbage, "start_at_equilibrium": True, "v": v_hold}) as inst:
        y0 = {b: inst.get(b) for b in OUTPUTS}
        # The FMU's own holding voltage (calculated parameter) is the independent one.
        np.testing.assert_allclose(inst.get("v_hold"), v_hold, rtol=1e-12, atol=1e-12)
        history = {b: [y0[b]] for b in OUTPUTS}
        for _ in range(1000):
            inst.step(1e-3)
            for b in OUTPUTS:
                history[b].append(inst.get(b))
        assert inst.time == pytest.approx(1.0)
    history = {b: np.array(h) for b, h in history.items()}

    np.testing.assert_array_equal(y0["q"], q0)
    np.testing.assert_array_equal(y0["dq"], 0.0)
    np.testing.assert_array_equal(y0["dtheta_m"], 0.0)
    np.testing.assert_allclose(y0["theta_m"], theta_m0, rtol=1e-13, atol=1e-13 / ref.r.min())
    np.testing.assert_allclose(y0["i_a"], i_a0, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(y0["tau_s"], g, rtol=1e-12, atol=1e-12 * np.abs(g).max())

    # ddq = D^-1 (tau_s - g) cancels exactly in exact arithmetic; in floating point tau_s carries
    # the rounding of K r theta_m (the largest term), so the scale is |D^-1| (K |r theta_m|).
    ddq_rounding_scale = np.abs(np.linalg.inv(ref.mass_matrix(q0))) @ (ref.K * np.abs(ref.r * theta_m0))
    assert np.all(np.abs(y0["ddq"]) <= 1e-9 * ddq_rounding_scale), (y0["ddq"], ddq_rounding_scale)

    # Constant over 1 s to 1e-9 of each quantity's natural scale: its own size, at least 1 in SI
    # units on the link side (rad, m, rad/s, m/s, A, N m) and 1/r on the rotor side (theta_m,
    # dtheta_m: one link-side unit seen through the gear). What remains is rounding: the state
    # is a fixed point of the exact flow, and the integrator's increments are the round-off of
    # f(x*) = O(eps K r theta_m / D) on the stiff wrist/z-axis oscillators.
    natural = {
        "q": np.maximum(np.abs(q0), 1.0),
        "dq": np.ones(n),
        "theta_m": np.maximum(np.abs(theta_m0), 1.0 / ref.r),
        "dtheta_m": 1.0 / ref.r,
        "i_a": np.maximum(np.abs(i_a0), 1.0),
        "tau_s": np.maximum(np.abs(g), 1.0),
        "ddq": ddq_rounding_scale,
    }
    drift = {}
    for b in OUTPUTS:
        dev = np.abs(history[b] - y0[b]).max(axis=0) / natural[b]
        drift[b] = float(dev.max())
        assert dev.max() <= 1e-9, f"{b} drifts from the equilibrium: {dev.tolist()} (of its scale)"
    record(f"equilibrium start, {which}, 1 s", ddq0_over_scale=float((np.abs(y0["ddq"]) / ddq_rounding_scale).max()),
           **{f"drift_{b}": d for b, d in drift.items()})


# ---------------------------------------------------------------------------------------------
# 4. zero voltage from the default state: joint 3 of the SCARA falls
# ---------------------------------------------------------------------------------------------


def test_scara_joint3_falls_under_gravity_with_zero_voltage(scara_plant):
    ref = RigidBodyReference(scara_plant.robot)
    n = 4
    names = [f"{b}[{i}]" for b in OUTPUTS for i in range(1, n + 1)]
    zero = {f"v[{i}]": 0.0 for i in range(1, n + 1)}  # v defaults to the holding voltage (§1.3)
    res = simulate_fmu(str(scara_plant.path), validate=True, stop_time=1.0, step_size=1e-3, output=names,
                       start_values=zero)
    t = res["time"]
    assert len(t) == 1001 and t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    y = {b: np.array([res[f"{b}[{i}]"] for i in range(1, n + 1)]).T for b in OUTPUTS}  # (1001, n)

    # What the reference says about the rest state (docs/MODEL.md §1: z2 points down, so joint 3 carries
    # links 3 and 4 and g3 = -(m3 + m4) 9.81).
    m34 = scara_plant.robot.joints[2].link.mass + scara_plant.robot.joints[3].link.mass
    z = np.zeros(n)
    g = ref.gravity(z)
    assert g[2] == pytest.approx(-m34 * 9.81, rel=1e-12)
    ddq0 = ref.flexible_ddq(z, z, z)
    assert ddq0[2] == pytest.approx(9.81, rel=1e-12)  # free fall: D33 = m3 + m4, decoupled
    assert np.abs(ddq0[[0, 1, 3]]).max() < 1e-12
    np.testing.assert_allclose(y["ddq"][0], ddq0, rtol=0, atol=1e-12)
    # Joint 3's motion is exactly linear: D33 and g3 do not depend on q3, and at q1 = q2 = q4 = 0,
    # at rest, it couples to no other joint (checked on the reference over its travel).
    for q3 in (0.0, 0.1, 0.3):
        qq = np.array([0.0, 0.0, q3, 0.0])
        D = ref.mass_matrix(qq)
        assert D[2, 2] == pytest.approx(m34, rel=1e-12)
        assert np.abs(D[2, [0, 1, 3]]).max() < 1e-12
        assert ref.gravity(qq)[2] == pytest.approx(g[2], rel=1e-12)
    # ... so its exact solution is a matrix exponential (x = q3, q3', theta_m3, theta_m3', Ia3, 1).
    K, r, J, B, R, L, Kb, Km = (getattr(ref, a)[2] for a in ("K", "r", "J", "B", "R", "L", "Kb", "Km"))
    A = np.zeros((6, 6))
    A[0, 1] = 1.0
    A[1, [0, 2, 5]] = -K / m34, K * r / m34, -g[2] / m34
    A[2, 3] = 1.0
    A[3, [0, 2, 3, 4]] = r * K / J, -r * r * K / J, -B / J, Km / J
    A[4, [3, 4]] = -Kb / L, -R / L
    E = expm(A * 1e-3)
    X = [np.array([0, 0, 0, 0, 0, 1.0])]
    for _ in range(1000):
        X.append(E @ X[-1])
    X = np.array(X)[:, :5]
    F = np.array([y[b][:, 2] for b in BLOCKS]).T
    err = np.abs(F - X).max(axis=0) / np.abs(X).max(axis=0)
    record("SCARA joint 3 falling, 1 s, vs exact linear solution", max_rel=float(err.max()))
    assert err.max() <= STATE_RTOL, f"joint 3 differs from the exact solution: {err.tolist()} (q, dq, th, dth, ia)"

    # The physics, in words: the link falls (q3 grows, down along z2) and stays below its start;
    # the spring stretches (tau_s3 < 0: it pushes the link up) and drags the rotor along
    # (theta_m3' >= 0), whose back-emf drives a negative current through the shorted armature.
    # The fall rate tends to r * r g3 / (B + Km Kb / R) (spring and rotor braking in balance).
    q3, ia3 = y["q"][:, 2], y["i_a"][:, 2]
    assert np.all(q3[1:] > 0.0)
    assert q3[-1] > 0.05
    assert np.all(y["tau_s"][1:, 2] < 0.0)
    assert np.all(y["dtheta_m"][:, 2] >= 0.0) and y["dtheta_m"][-1, 2] > 1.0
    assert np.all(ia3 <= 0.0) and ia3[-1] < -0.5
    creep = r * r * abs(g[2]) / (B + Km * Kb / R)  # m/s
    mean_rate = (q3[-1] - q3[500]) / 0.5
    assert mean_rate == pytest.approx(creep, rel=0.5), (mean_rate, creep)
    # The other joints stay put.
    for b in OUTPUTS:
        assert np.abs(y[b][:, [0, 1, 3]]).max() < 1e-9, f"{b} of joints 1, 2, 4 moved"


# ---------------------------------------------------------------------------------------------
# 5. communication steps against solve_ivp
# ---------------------------------------------------------------------------------------------


# The model is compared with internal steps of 1e-5 s: there the FMU's own truncation error
# (ETDRK4, 4th order) is ~1e-11 (measured by halving), far below the 1e-7 target, so what is
# compared is the model, at an accuracy the reference (~1e-12, two unrelated methods agree)
# can certify. At the default max_internal_step the difference is the integrator's truncation
# error; it is recorded, and shown to be that by its convergence at the method's order
# (test_default_integrator_error_is_truncation_error).
FINE_STEP = 1e-5


def _random_inputs(n, rng):
    return rng.uniform(-20.0, 20.0, n), rng.uniform(-1.0, 1.0, n)


def _fmu_trajectory(plant, s, v, phi, steps, h=1e-3, **settings):
    with plant.instance({**s, "v": v, "phi": phi, **settings}) as inst:
        xs = [inst.state()]
        for _ in range(steps):
            inst.step(h)
            xs.append(inst.state())
    return np.array(xs)


def _case(plant, salt):
    rng = np.random.default_rng(SEED + salt + plant.n)
    s = random_state(plant.robot, rng)
    v, phi = _random_inputs(plant.n, rng)
    return s, v, phi


@pytest.mark.parametrize("which", ["scara", "puma"])
def test_one_step_matches_solve_ivp(which, request):
    plant: PlantFmu = request.getfixturevalue(f"{which}_plant")
    ref = RigidBodyReference(plant.robot)
    n = plant.n
    s, v, phi = _case(plant, 5)
    x0 = state_vector(s)
    radau = integrate(ref, x0, v, phi, 1e-3, method="Radau").y[:, -1]
    dop = integrate(ref, x0, v, phi, 1e-3, method="DOP853").y[:, -1]
    # Two unrelated methods (implicit Radau IIA 5 with Pinocchio's analytical Jacobian, explicit
    # Dormand-Prince 8) agree to ~1e-12: that is how good the reference is.
    ref_err = float(block_errors(radau, dop, n).max())
    assert ref_err <= 1e-10, f"the reference integrations disagree: {ref_err}"
    fine = _fmu_trajectory(plant, s, v, phi, 1, max_internal_step=FINE_STEP)[-1]
    err = block_errors(fine, radau, n)
    default = _fmu_trajectory(plant, s, v, phi, 1)[-1]
    record(
        f"one 1 ms step vs solve_ivp, {which}",
        max_internal_step_1e_5=float(err.max()),
        default_settings=float(block_errors(default, radau, n).max()),
        default_max_internal_step=float(plant.start("max_internal_step")),
        radau_vs_dop853=ref_err,
    )
    assert err.max() <= STATE_RTOL, f"(q, dq, theta_m, dtheta_m, i_a): {err.tolist()}"


@pytest.fixture(scope="module")
def reference_100_steps():
    """Per robot: a random state and inputs, and the reference at every 1 ms over 0.1 s
    (computed once per module: get(request, which))."""
    cache = {}

    def get(request, which):
        plant = request.getfixturevalue(f"{which}_plant")
        if which not in cache:
            s, v, phi = _case(plant, 100)
            t = np.arange(101) * 1e-3
            X = integrate(RigidBodyReference(plant.robot), state_vector(s), v, phi, 0.1, t_eval=t).y.T
            cache[which] = (s, v, phi, X)
        return (plant, *cache[which])

    return get


@pytest.mark.parametrize("which", ["scara", "puma"])
def test_100_steps_match_solve_ivp(which, reference_100_steps, request):
    """0.1 s (100 communication steps) with constant inputs."""
    plant, s, v, phi, X = reference_100_steps(request, which)
    err = block_errors(_fmu_trajectory(plant, s, v, phi, 100, max_internal_step=FINE_STEP), X, plant.n)
    default = block_errors(_fmu_trajectory(plant, s, v, phi, 100), X, plant.n).max()
    record(f"100 steps (0.1 s) vs solve_ivp, {which}", max_internal_step_1e_5=float(err.max()),
           default_settings=float(default))
    assert err.max() <= STATE_RTOL, f"(q, dq, theta_m, dtheta_m, i_a): {err.tolist()}"


@pytest.mark.parametrize("which", ["scara", "puma"])
def test_default_integrator_error_is_truncation_error(which, reference_100_steps, request):
    """At the default internal step h0 the difference to the reference is the integrator's
    truncation error: it shrinks on halving h0, at the rate of the method's order.

    The Puma 560 (h0 = 0.1 ms) resolves all its modes: ETDRK4, fourth order, so from h0 to h0/2
    the error shrinks by ~2^4 = 16 over 100 steps (asymptotic range: 10..24; over one step the
    ratio may be lower, exponential RK4's local order dropping on stiff problems, Hochbruck &
    Ostermann 2005: at least 6 there, i.e. better than third order).

    The SCARA's h0 = 1 ms does not resolve its 4176 rad/s mode (ω h0 = 4.2, > 0.7): that mode
    gets the midpoint treatment (flexible-robot/INTEGRATOR.md), whose frozen midpoint inertia is
    second order in the step, so the error must shrink at least by 2^2 = 4 on halving (measured
    from 1 ms: 20.5 over one step, 10.2 over 100 steps; from 0.5 ms, also treated: 4.5 and 6.7)."""
    plant, s, v, phi, X = reference_100_steps(request, which)
    h0 = float(plant.start("max_internal_step"))
    ratios = {}
    for steps in (1, 100):
        e1 = block_errors(_fmu_trajectory(plant, s, v, phi, steps, max_internal_step=h0), X[: steps + 1], plant.n)
        e2 = block_errors(_fmu_trajectory(plant, s, v, phi, steps, max_internal_step=h0 / 2), X[: steps + 1], plant.n)
        ratios[steps] = float(e1.max() / e2.max())
    record(f"default integrator convergence, {which}", h0=h0, ratio_1_step=ratios[1], ratio_100_steps=ratios[100])
    for steps, ratio in ratios.items():
        if which == "scara":
            low = 4.0
        else:
            low = 6.0 if steps == 1 else 10.0
        assert low <= ratio <= 24.0, f"{steps} steps: error ratio {ratio} for h0 = {h0} -> h0/2"


def test_one_step_with_changed_motor_parameters(scara_plant):
    """J, B, R, L, Kb, Km, K, r changed through FMI; v[1] beyond v_max (the plant applies it)."""
    doc = toml_doc(SCARA_TOML)
    changes = {
        "J[1]": 0.0003, "B[2]": 0.002, "R[3]": 2.0, "L[4]": 0.002, "Kb[1]": 0.3, "Km[2]": 0.2,
        "K[3]": 900.0, "r[4]": 0.02, "v_max[1]": 10.0,
    }  # fmt: skip
    for name, value in changes.items():
        doc_set(doc, name, value)
    ref = RigidBodyReference(parse_robot(doc))
    rng = np.random.default_rng(SEED + 6)
    s = random_state(ref.robot, rng)
    v, phi = _random_inputs(4, rng)
    v[0] = 30.0  # > v_max[1] = 10 V
    X = integrate(ref, state_vector(s), v, phi, 1e-3).y[:, -1]
    fmu = _fmu_trajectory(scara_plant, {**s, **changes}, v, phi, 1, max_internal_step=FINE_STEP)[-1]
    err = block_errors(fmu, X, 4)
    record("one step with changed motor parameters, SCARA", max_rel=float(err.max()))
    assert err.max() <= STATE_RTOL, err
    # ... and they did change the step.
    default = _fmu_trajectory(scara_plant, s, v, phi, 1, max_internal_step=FINE_STEP)[-1]
    assert block_errors(default, X, 4).max() > 1e3 * STATE_RTOL


# ---------------------------------------------------------------------------------------------
# 6. the 12-joint chain
# ---------------------------------------------------------------------------------------------


def test_chain12_builds_runs_and_matches_pinocchio(chain12_plant):
    plant = chain12_plant
    assert plant.n == 12 and sum(not j.revolute for j in plant.robot.joints) == 1
    ref = RigidBodyReference(plant.robot)
    rng = np.random.default_rng(SEED + 12)
    worst = 0.0
    for k in range(3):
        s = random_state(plant.robot, rng)
        with plant.instance(s) as inst:
            ddq = inst.get("ddq")
        q, dq, th = s["q0"], s["dq0"], s["theta_m0"]
        rel = ddq_rel(ddq, ref.flexible_ddq(q, dq, th), ddq_scale(ref, q, dq, th))
        worst = max(worst, float(rel.max()))
        assert rel.max() <= DDQ_RTOL, (k, rel)
    # Smoke: 0.1 s from rest with random voltages; then one step against the reference.
    v, phi = _random_inputs(12, rng)
    xs = _fmu_trajectory(plant, {}, v, phi, 100)
    assert np.all(np.isfinite(xs)) and np.abs(xs[-1]).max() > 0.0
    s = random_state(plant.robot, rng)
    X = integrate(ref, state_vector(s), v, phi, 1e-3).y[:, -1]
    err = block_errors(_fmu_trajectory(plant, s, v, phi, 1, max_internal_step=FINE_STEP)[-1], X, 12).max()
    default = block_errors(_fmu_trajectory(plant, s, v, phi, 1)[-1], X, 12).max()
    record("12-joint chain", ddq_max_rel=worst, one_step_max_internal_step_1e_5=float(err),
           one_step_default_settings=float(default))
    assert err <= STATE_RTOL, err


# ---------------------------------------------------------------------------------------------
# 7. a bad robot description stops build-fmu with the field's name
# ---------------------------------------------------------------------------------------------


def _edit_joint(text: str, joint: int, old: str, new: str) -> str:
    """Replaces the first line `old` in the `joint`-th (0-based) [[joints]] section."""
    parts = text.split("[[joints]]")
    section = parts[joint + 1]
    pattern = re.compile(rf"^{re.escape(old)}$", re.M)
    assert pattern.search(section), (joint, old)
    parts[joint + 1] = pattern.sub(new, section, count=1)
    return "[[joints]]".join(parts)


@pytest.mark.parametrize(
    "case,joint,old,new,field",
    [
        ("negative-mass", 1, "mass = 19.1", "mass = -19.1", "joint 2 link.mass"),
        ("missing-K", 2, "K = 750.0", "", "joint 3 motor.K"),
    ],
)
def test_bad_description_fails_build_naming_the_field(case, joint, old, new, field, tmp_path, scara_plant):
    bad = tmp_path / f"{case}.toml"
    bad.write_text(_edit_joint(SCARA_TOML.read_text(), joint, old, new))
    # The Python loader rejects it too (with the plant's declared minima), naming the same place
    # (its own wording: "joint 3 motor: missing key(s) ['K']").
    parent, key = field.rsplit(".", 1)
    with pytest.raises(RobotDescriptionError, match=re.escape(parent) + ".*" + key):
        load_robot(bad, minima=parameter_minima(scara_plant.path))
    out = tmp_path / "out"
    proc = run_build_fmu(out, bad)
    assert proc.returncode != 0, f"build-fmu accepted {case}:\n{proc.stdout}\n{proc.stderr}"
    assert field in proc.stderr, proc.stderr
    assert not (out / "Plant.fmu").exists()
