"""Tiny FMI 2.0 co-simulation FMUs written in C, built with gcc, to test the cosim master now.

They carry the docs/MODEL.md §7 variable names but trivial, exactly reproducible dynamics (2 joints):

MockTrajectory  outputs q_ref[i] = q_end[i]*s, dq_ref[i] = q_end[i]/t_f (0 after t_f),
                ddq_ref[i] = 0, s = min(t/t_f, 1); parameters q_end[i], t_f.
MockDafc        inputs q_ref, dq_ref, q, dq; state z[i]; outputs (direct feedthrough)
                e = q_ref - q, v = kp e + kd (dq_ref - dq) + (use_integral ? ki z : 0),
                yhat[i,1] = z, yhat[i,2] = 2 z; doStep: z += h e (e of the inputs at t_k).
                Parameters kp, kd, ki (Real), use_integral (Boolean).
MockMfpic       as MockDafc plus inputs tau_s, dtheta_m: v += -0.01 tau_s + 0.001 dtheta_m;
                outputs v, tau_d = kp e.
MockPlant       inputs v, phi; states q, dq; outputs q, dq, tau_s = 0.5 q, dtheta_m = 2 dq,
                ddq = v - phi - c dq; doStep: a = v - phi - c dq, dq += h a, q += h dq.
                Parameters q0[i], c. Initial q = q0.

`reference_loop` computes the same closed loop in Python for both master orders.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np

N = 2

# (name, vr, causality, variability, initial, start)  -- Real unless in BOOLEANS
def _vars(role: str) -> list[tuple]:
    v: list[tuple] = []
    vr = 0

    def add(name, causality, variability="continuous", initial=None, start=None):
        nonlocal vr
        v.append((name, vr, causality, variability, initial, start))
        vr += 1

    idx = range(1, N + 1)
    if role == "trajectory":
        for i in idx:
            add(f"q_ref[{i}]", "output", initial="calculated")
        for i in idx:
            add(f"dq_ref[{i}]", "output", initial="calculated")
        for i in idx:
            add(f"ddq_ref[{i}]", "output", initial="calculated")
        for i in idx:
            add(f"q_end[{i}]", "parameter", "fixed", "exact", 1.0)
        add("t_f", "parameter", "fixed", "exact", 1.0)
    elif role in ("dafc", "mfpic"):
        ins = ["q_ref", "dq_ref", "q", "dq"] + (["tau_s", "dtheta_m"] if role == "mfpic" else [])
        for base in ins:
            for i in idx:
                add(f"{base}[{i}]", "input", start=0.0)
        for i in idx:
            add(f"v[{i}]", "output", initial="calculated")
        if role == "dafc":
            for i in idx:
                add(f"e[{i}]", "output", initial="calculated")
            for i in idx:
                for l in (1, 2):
                    add(f"yhat[{i},{l}]", "output", initial="calculated")
        else:
            for i in idx:
                add(f"tau_d[{i}]", "output", initial="calculated")
        add("kp", "parameter", "fixed", "exact", 1.0)
        add("kd", "parameter", "fixed", "exact", 0.0)
        add("ki", "parameter", "fixed", "exact", 0.0)
    elif role == "plant":
        for base in ("v", "phi"):
            for i in idx:
                add(f"{base}[{i}]", "input", start=0.0)
        for base in ("q", "dq", "tau_s", "dtheta_m", "ddq"):
            for i in idx:
                add(f"{base}[{i}]", "output", initial="calculated")
        for i in idx:
            add(f"q0[{i}]", "parameter", "fixed", "exact", 0.0)
        add("c", "parameter", "fixed", "exact", 0.0)
    else:
        raise ValueError(role)
    return v


BOOLEANS = {"dafc": [("use_integral", 0)], "mfpic": [("use_integral", 0)]}

MODEL_IDS = {"trajectory": "MockTrajectory", "dafc": "MockDafc", "mfpic": "MockMfpic", "plant": "MockPlant"}

ROLE_CODE = {
    "trajectory": r"""
static void compute(Inst *m) {
    double tf = m->r[VR_t_f];
    double s = m->time / tf; if (s > 1.0) s = 1.0; if (s < 0.0) s = 0.0;
    for (int i = 0; i < NJ; i++) {
        m->r[VR_q_ref_1 + i] = m->r[VR_q_end_1 + i] * s;
        m->r[VR_dq_ref_1 + i] = (m->time < tf) ? m->r[VR_q_end_1 + i] / tf : 0.0;
        m->r[VR_ddq_ref_1 + i] = 0.0;
    }
}
static void init_state(Inst *m) { (void)m; }
static void step(Inst *m, double h) { (void)m; (void)h; }
""",
    "dafc": r"""
static void compute(Inst *m) {
    for (int i = 0; i < NJ; i++) {
        double e = m->r[VR_q_ref_1 + i] - m->r[VR_q_1 + i];
        double de = m->r[VR_dq_ref_1 + i] - m->r[VR_dq_1 + i];
        double v = m->r[VR_kp] * e + m->r[VR_kd] * de;
        if (m->b[0]) v += m->r[VR_ki] * m->z[i];
        m->r[VR_v_1 + i] = v;
        m->r[VR_e_1 + i] = e;
        m->r[VR_yhat_1_1 + 2 * i] = m->z[i];
        m->r[VR_yhat_1_1 + 2 * i + 1] = 2.0 * m->z[i];
    }
}
static void init_state(Inst *m) { for (int i = 0; i < NJ; i++) m->z[i] = 0.0; }
static void step(Inst *m, double h) {
    for (int i = 0; i < NJ; i++) m->z[i] += h * (m->r[VR_q_ref_1 + i] - m->r[VR_q_1 + i]);
}
""",
    "mfpic": r"""
static void compute(Inst *m) {
    for (int i = 0; i < NJ; i++) {
        double e = m->r[VR_q_ref_1 + i] - m->r[VR_q_1 + i];
        double de = m->r[VR_dq_ref_1 + i] - m->r[VR_dq_1 + i];
        double v = m->r[VR_kp] * e + m->r[VR_kd] * de;
        if (m->b[0]) v += m->r[VR_ki] * m->z[i];
        v += -0.01 * m->r[VR_tau_s_1 + i] + 0.001 * m->r[VR_dtheta_m_1 + i];
        m->r[VR_v_1 + i] = v;
        m->r[VR_tau_d_1 + i] = m->r[VR_kp] * e;
    }
}
static void init_state(Inst *m) { for (int i = 0; i < NJ; i++) m->z[i] = 0.0; }
static void step(Inst *m, double h) {
    for (int i = 0; i < NJ; i++) m->z[i] += h * (m->r[VR_q_ref_1 + i] - m->r[VR_q_1 + i]);
}
""",
    "plant": r"""
static void compute(Inst *m) {
    for (int i = 0; i < NJ; i++) {
        m->r[VR_q_1 + i] = m->z[i];
        m->r[VR_dq_1 + i] = m->z[NJ + i];
        m->r[VR_tau_s_1 + i] = 0.5 * m->z[i];
        m->r[VR_dtheta_m_1 + i] = 2.0 * m->z[NJ + i];
        m->r[VR_ddq_1 + i] = m->r[VR_v_1 + i] - m->r[VR_phi_1 + i] - m->r[VR_c] * m->z[NJ + i];
    }
}
static void init_state(Inst *m) {
    for (int i = 0; i < NJ; i++) { m->z[i] = m->r[VR_q0_1 + i]; m->z[NJ + i] = 0.0; }
}
static void step(Inst *m, double h) {
    for (int i = 0; i < NJ; i++) {
        double a = m->r[VR_v_1 + i] - m->r[VR_phi_1 + i] - m->r[VR_c] * m->z[NJ + i];
        m->z[NJ + i] += h * a;
        m->z[i] += h * m->z[NJ + i];
    }
}
""",
}

COMMON_C = r"""
#include <stdlib.h>
#include <string.h>
#include <math.h>
typedef void *fmi2Component; typedef void *fmi2ComponentEnvironment; typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference; typedef double fmi2Real; typedef int fmi2Integer;
typedef int fmi2Boolean; typedef char fmi2Char; typedef const fmi2Char *fmi2String; typedef char fmi2Byte;
typedef int fmi2Status; /* 0 OK, 3 Error */
#define OK 0
#define ERR 3
typedef struct { double r[NR]; int b[NB > 0 ? NB : 1]; double z[16]; double time; int phase; } Inst;
/* phase: 0 instantiated, 1 init mode, 2 step mode, 3 terminated */
#define EXPORT __attribute__((visibility("default")))
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { (void)c; (void)on; (void)n; (void)cat; return OK; }
EXPORT fmi2Component fmi2Instantiate(fmi2String name, int type, fmi2String guid, fmi2String res, const void *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)res; (void)cb; (void)vis; (void)log;
    if (!name || !name[0] || type != 1 || !guid || strcmp(guid, GUID) != 0) return NULL;
    Inst *m = calloc(1, sizeof(Inst));
    set_start(m);
    return m;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real ts) {
    (void)td; (void)tol; (void)sd; (void)ts; Inst *m = c; if (m->phase != 0) return ERR; m->time = t0; return OK; }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { Inst *m = c; if (m->phase != 0) return ERR; m->phase = 1; return OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { Inst *m = c; if (m->phase != 1) return ERR; init_state(m); m->phase = 2; return OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { Inst *m = c; m->phase = 3; return OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { (void)c; return ERR; }
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *m = c; if (m->phase == 2) compute(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NR) return ERR; v[k] = m->r[vr[k]]; } return OK; }
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR) return ERR;
        if (m->phase == 2 && !is_input(vr[k])) return ERR;  /* only inputs in step mode */
        m->r[vr[k]] = v[k];
    }
    return OK; }
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { (void)c; (void)vr; (void)v; return n ? ERR : OK; }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { (void)c; (void)vr; (void)v; return n ? ERR : OK; }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Inst *m = c; for (size_t k = 0; k < n; k++) { if (vr[k] >= NB) return ERR; v[k] = m->b[vr[k]]; } return OK; }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Inst *m = c; if (m->phase == 2) return ERR;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NB) return ERR; m->b[vr[k]] = v[k] != 0; } return OK; }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { (void)c; (void)vr; (void)v; return n ? ERR : OK; }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { (void)c; (void)vr; (void)v; return n ? ERR : OK; }
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return ERR; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return ERR; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return ERR; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return ERR; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return ERR; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)s; (void)b; (void)n; return ERR; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real r[]) {
    (void)c; (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)r; return ERR; }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { (void)c; (void)vr; (void)n; (void)o; (void)v; return ERR; }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { (void)c; (void)vr; (void)n; (void)o; (void)v; return ERR; }
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nos) {
    (void)nos; Inst *m = c;
    if (m->phase != 2 || !(h > 0.0) || fabs(t - m->time) > 1e-9 * (1.0 + fabs(t))) return ERR;
    step(m, h);
    m->time = t + h;
    return OK; }
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return ERR; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, int k, fmi2Status *v) { (void)c; (void)k; (void)v; return ERR; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, int k, fmi2Real *v) { (void)c; (void)k; (void)v; return ERR; }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, int k, fmi2Integer *v) { (void)c; (void)k; (void)v; return ERR; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, int k, fmi2Boolean *v) { (void)c; (void)k; (void)v; return ERR; }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, int k, fmi2String *v) { (void)c; (void)k; (void)v; return ERR; }
"""


def _macro(name: str) -> str:
    return "VR_" + re.sub(r"[\[\],]", "_", name).rstrip("_").replace("__", "_")


def _model_description(role: str, guid: str) -> str:
    mid = MODEL_IDS[role]
    rows = []
    index_of = {}
    k = 0
    for name, vr, caus, var, init, start in _vars(role):
        k += 1
        index_of[name] = k
        attrs = f'name="{name}" valueReference="{vr}" causality="{caus}" variability="{var}"'
        if init:
            attrs += f' initial="{init}"'
        real = f'<Real start="{start!r}"/>' if start is not None else "<Real/>"
        rows.append(f"    <ScalarVariable {attrs}>{real}</ScalarVariable>")
    for name, vr in BOOLEANS.get(role, []):
        k += 1
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="parameter" '
            f'variability="fixed" initial="exact"><Boolean start="false"/></ScalarVariable>'
        )
    outs = [index_of[n] for n, _, c, *_ in _vars(role) if c == "output"]
    unknowns_out = "\n".join(f'      <Unknown index="{i}"/>' for i in outs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{mid}" guid="{guid}" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{mid}" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns_out}
    </Outputs>
    <InitialUnknowns>
{unknowns_out}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def gcc_available() -> bool:
    return shutil.which("gcc") is not None


def build(role: str, out_dir: Path, file_name: str | None = None) -> Path:
    """Compile and zip the mock FMU for `role`; returns the .fmu path."""
    mid = MODEL_IDS[role]
    guid = f"{{mock-{role}-0001}}"
    work = out_dir / f"build-{role}"
    (work / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    variables = _vars(role)
    inputs = [vr for _, vr, c, *_ in variables if c == "input"]
    defines = [f"#define NJ {N}", f"#define NR {len(variables)}", f"#define NB {len(BOOLEANS.get(role, []))}",
               f'#define GUID "{guid}"']
    defines += [f"#define {_macro(n)} {vr}" for n, vr, *_ in variables]
    start_lines = [f"    m->r[{vr}] = {float(s)!r};" for _, vr, _, _, _, s in variables if s is not None]
    is_input = " || ".join(f"vr == {vr}" for vr in inputs) or "0"
    src = "\n".join(defines) + "\n" + COMMON_C.split("#define EXPORT")[0]
    src += "\nstatic void set_start(Inst *m) {\n" + "\n".join(start_lines) + "\n}\n"
    src += f"static int is_input(unsigned vr) {{ return {is_input}; }}\n"
    src += ROLE_CODE[role]
    src += "#define EXPORT" + COMMON_C.split("#define EXPORT", 1)[1]
    c_file = work / f"{mid}.c"
    c_file.write_text(src)
    so = work / "binaries" / "linux64" / f"{mid}.so"
    subprocess.run(
        ["gcc", "-shared", "-fPIC", "-O1", "-Wall", "-Werror", "-fvisibility=hidden", "-o", str(so), str(c_file), "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    fmu = out_dir / (file_name or f"{mid}.fmu")
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", _model_description(role, guid))
        zf.write(so, f"binaries/linux64/{mid}.so")
    return fmu


def reference_loop(order: str, n_steps: int, h: float, *, q_end, t_f, kp, kd, ki, use_integral,
                   q0, c, phi=None, mfpic=False) -> dict[str, np.ndarray]:
    """The mocks' closed loop in plain Python, both master orders. Rows t_0..t_N.

    Returns the plant's q and the v it held, per communication point, and the controller's
    recorded outputs (v as read at each point, per cosim's recording rule).
    """
    q_end = np.asarray(q_end, float)
    q0 = np.asarray(q0, float)
    phi_fn = (lambda t: np.zeros(N)) if phi is None else phi
    z = np.zeros(N)
    q = q0.copy()
    dq = np.zeros(N)

    def traj(t):
        s = min(max(t / t_f, 0.0), 1.0)
        return q_end * s, (q_end / t_f if t < t_f else np.zeros(N))

    def ctrl_out(u):
        qr, dqr, qq, dqq, ts, dth = u
        e = qr - qq
        v = kp * e + kd * (dqr - dqq)
        if use_integral:
            v = v + ki * z
        if mfpic:
            v = v - 0.01 * ts + 0.001 * dth
        return v

    rows_q, rows_pv, rows_cv = [], [], []
    t = 0.0
    qr, dqr = traj(t)
    u = (qr, dqr, q.copy(), dq.copy(), 0.5 * q, 2.0 * dq)
    v_plant = ctrl_out(u)
    rows_q.append(q.copy()), rows_pv.append(v_plant.copy()), rows_cv.append(v_plant.copy())
    for k in range(n_steps):
        t = k * h
        ph = phi_fn(t)
        # step all: controller state with its inputs u, plant with v_plant
        z = z + h * (u[0] - u[2])
        a = v_plant - ph - c * dq
        dq = dq + h * a
        q = q + h * dq
        t1 = (k + 1) * h
        qr, dqr = traj(t1)
        if order == "sample-hold":
            u = (qr, dqr, q.copy(), dq.copy(), 0.5 * q, 2.0 * dq)
            v_plant = ctrl_out(u)
            v_rec = v_plant
        else:
            v_rec = ctrl_out(u)  # state at t1, inputs of t_k
            v_plant = v_rec
            u = (qr, dqr, q.copy(), dq.copy(), 0.5 * q, 2.0 * dq)
        rows_q.append(q.copy()), rows_pv.append(v_plant.copy()), rows_cv.append(v_rec.copy())
    return {"q": np.array(rows_q), "plant_v": np.array(rows_pv), "ctrl_v": np.array(rows_cv)}


def loop_connections(role: str) -> list[tuple[str, str, str, str]]:
    """The mock loop's connections, listed by hand (the test's own statement of the wiring):
    q_ref, dq_ref from the trajectory; q, dq (and the MFPIC's tau_s, dtheta_m) from the plant;
    the plant's v from the controller."""
    idx = range(1, N + 1)
    out = [("trajectory", f"{b}[{i}]", "controller", f"{b}[{i}]") for b in ("q_ref", "dq_ref") for i in idx]
    plant_out = ["q", "dq"] + (["tau_s", "dtheta_m"] if role == "mfpic" else [])
    out += [("plant", f"{b}[{i}]", "controller", f"{b}[{i}]") for b in plant_out for i in idx]
    out += [("controller", f"v[{i}]", "plant", f"v[{i}]") for i in idx]
    return out


def write_ssp(path: Path, connections) -> Path:
    """A minimal SSP (SystemStructure.ssd with the three elements and the connections) at path."""
    conns = "\n".join(
        f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
        for a, b, c, d in connections)
    ssd = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="mock" version="1.0">
  <ssd:System name="loop">
    <ssd:Elements>
      <ssd:Component name="trajectory" source="resources/t.fmu"/>
      <ssd:Component name="controller" source="resources/c.fmu"/>
      <ssd:Component name="plant" source="resources/p.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
{conns}
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
    return path
