"""The closed loop's connections, read from the SSP package that build-fmu writes
(`ClosedLoop-Dafc.ssp`, `ClosedLoop-Mfpic.ssp`; build-fmu/src/ssp.rs is the one place that derives
them from the FMUs' model descriptions). Every master here (cosim, libcosim, ecos) wires the loop
from it, and checks it against the FMUs it is given.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .wiring import ROLES, Connection, CosimError, ModelDesc

SSD_FILE = "SystemStructure.ssd"
SSD_NAMESPACE = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def loop_ssp(controller_fmu: str | Path) -> Path:
    """The SSP of the loop around controller_fmu: ClosedLoop-<its file stem>.ssp beside it. An
    FMI 3.0 controller (Dafc-fmi3.fmu) has the SSP of its FMI 2.0 twin (ClosedLoop-Dafc.ssp):
    the connections and presets name the same variables, element names under FMI 3.0 ("v[1]" of
    the array v); no master here loads an FMI 3.0 SSP (libcosimpy 0.0.6 cannot load FMI 3.0
    FMUs, ecos 0.7.2 reads an array variable as one scalar, fmpy 0.3.32's simulate_ssp makes
    FMU2Slave instances only), so build-fmu writes none."""
    p = Path(controller_fmu)
    stem = p.stem[: -len("-fmi3")] if p.stem.endswith("-fmi3") else p.stem
    return p.with_name(f"ClosedLoop-{stem}.ssp")


def read_connections(ssp: str | Path) -> list[Connection]:
    """(start element, start connector, end element, end connector) of every ssd:Connection, in
    file order. CosimError if the file is missing, not an SSP, or names an element that is not one
    of the roles trajectory, controller, plant."""
    path = Path(ssp)
    if not path.is_file():
        raise CosimError(f"SSP not found: {path} (build-fmu writes it beside the FMUs)")
    try:
        with zipfile.ZipFile(path) as zf:
            root = ET.fromstring(zf.read(SSD_FILE))
    except (zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise CosimError(f"{path}: not an SSP with a readable {SSD_FILE}: {exc}") from None
    out: list[Connection] = []
    for c in root.iter(f"{{{SSD_NAMESPACE}}}Connection"):
        conn = (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        if None in conn or conn[0] not in ROLES or conn[2] not in ROLES:
            raise CosimError(f"{path}: connection {conn} does not join two of the elements {ROLES}")
        out.append(conn)  # type: ignore[arg-type]
    if not out:
        raise CosimError(f"{path}: no connections")
    return out


def loop_connections(ssp: str | Path, desc: dict[str, ModelDesc]) -> list[Connection]:
    """read_connections(ssp), checked against the FMUs in desc (role -> ModelDesc): each start is a
    Real output and each end a Real input of its FMU, no input has two sources, every Real input
    of the controller is connected and the plant's voltages v[i] come from the controller."""
    conns = read_connections(ssp)
    seen: dict[tuple[str, str], Connection] = {}
    for conn in conns:
        src, sn, dst, dn = conn
        s, d = desc[src].var(sn), desc[dst].var(dn)
        if s.causality != "output" or d.causality != "input" or s.type != "Real" or d.type != "Real":
            raise CosimError(f"{ssp}: {src}.{sn} -> {dst}.{dn} does not connect a Real output to a Real input")
        if (dst, dn) in seen:
            raise CosimError(f"{ssp}: {dst}.{dn} has two sources: {seen[(dst, dn)][:2]} and {(src, sn)}")
        seen[(dst, dn)] = conn
    unwired = [nm for nm in desc["controller"].names("input") if ("controller", nm) not in seen]
    if unwired:
        raise CosimError(f"{ssp}: controller inputs with no connection: {unwired}")
    v = [(dst, dn) for dst, dn in seen if dst == "plant" and dn.startswith("v[")]
    if not v or any(seen[k][0] != "controller" for k in v):
        raise CosimError(f"{ssp}: the plant's inputs v[i] must all come from the controller")
    return conns
