"""Named parameter sets of the closed loop (`paper`, `stable`, `stable-0.2ms`), read from the SSP
package that build-fmu writes (build-fmu/src/presets.rs is where they are made): each is an SSP 1.0
parameter-values file `resources/<name>.ssv` bound to the controller by an `ssd:ParameterBinding`,
with the communication step it is designed for in the annotation `org.fjrobot.preset`.

`stable` holds the adaptation gains alpha of the stability analysis (docs/MODEL.md §6), computed
when the FMUs were built, for the robot they were built for; nothing here repeats its numbers.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .wiring import CosimError

SSD_FILE = "SystemStructure.ssd"
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
PRESET_ANNOTATION = "org.fjrobot.preset"
PRESET_NS = "urn:fjrobot:preset"
DEFAULT_STEP = 1e-3


@dataclass(frozen=True)
class Preset:
    """One named parameter set of the controller: its values (structured FMI names) and the
    communication step it is meant for."""

    name: str
    description: str
    step: float
    values: dict[str, float] = field(default_factory=dict)
    component: str = "controller"


def _parse_ssv(text: bytes, where: str, component: str) -> Preset:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise CosimError(f"{where}: not XML: {exc}") from None
    if root.tag != f"{{{SSV_NS}}}ParameterSet":
        raise CosimError(f"{where}: the root is {root.tag}, not an SSP 1.0 ssv:ParameterSet")
    values: dict[str, float] = {}
    for p in root.iter(f"{{{SSV_NS}}}Parameter"):
        real = p.find(f"{{{SSV_NS}}}Real")
        if real is None or p.get("name") is None:
            raise CosimError(f"{where}: parameter {p.get('name')!r} is not a named ssv:Real")
        values[p.get("name")] = float(real.get("value"))
    step = None
    for a in root.iter(f"{{{SSC_NS}}}Annotation"):
        if a.get("type") == PRESET_ANNOTATION:
            e = a.find(f"{{{PRESET_NS}}}Experiment")
            if e is not None and e.get("stepSize") is not None:
                step = float(e.get("stepSize"))
    if step is None:
        raise CosimError(f"{where}: no {PRESET_ANNOTATION} annotation with the preset's stepSize")
    return Preset(root.get("name", ""), root.get("description", ""), step, values, component)


def read_presets(ssp: str | Path) -> dict[str, Preset]:
    """Every preset bound in the SSP (name -> Preset), in binding order. CosimError if the file is
    not an SSP or a bound .ssv is missing or malformed."""
    path = Path(ssp)
    if not path.is_file():
        raise CosimError(f"SSP not found: {path} (build-fmu writes it beside the FMUs)")
    out: dict[str, Preset] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            ssd = ET.fromstring(zf.read(SSD_FILE))
            for comp in ssd.iter(f"{{{SSD_NS}}}Component"):
                for b in comp.iter(f"{{{SSD_NS}}}ParameterBinding"):
                    source = b.get("source")
                    if not source:
                        continue
                    try:
                        text = zf.read(source)
                    except KeyError:
                        raise CosimError(f"{path}: the binding {source} is not in the package") from None
                    preset = _parse_ssv(text, f"{path}:{source}", comp.get("name", ""))
                    out[preset.name] = preset
    except (zipfile.BadZipFile, KeyError, ET.ParseError) as exc:
        raise CosimError(f"{path}: not an SSP with a readable {SSD_FILE}: {exc}") from None
    return out


def get_preset(ssp: str | Path, name: str) -> Preset:
    """The preset `name` of the SSP; CosimError naming the ones it has otherwise."""
    presets = read_presets(ssp)
    if name not in presets:
        have = ", ".join(presets) or "none (rebuild the FMUs with build-fmu)"
        raise CosimError(f"{ssp}: no preset {name!r}; it has: {have}")
    return presets[name]


def resolve(ssp: str | Path, preset: str | None, params: Mapping[str, Any] | None,
            step: float | None) -> tuple[dict[str, Any] | None, float]:
    """The controller parameters and step of a run: the preset's values under `params` (an
    explicit parameter wins), and the preset's step unless `step` is given (default 1 ms)."""
    if preset is None:
        return (dict(params) if params else None), (DEFAULT_STEP if step is None else float(step))
    p = get_preset(ssp, preset)
    merged: dict[str, Any] = dict(p.values)
    merged.update(params or {})
    return merged, (p.step if step is None else float(step))
