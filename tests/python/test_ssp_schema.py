"""The closed-loop SSPs against the SSP 1.0 XML schemas (the XSDs fmpy ships under
fmpy/ssp/schema/), validated with lxml: SystemStructure.ssd, and any .ssv parameter file in the
package. Also what OMSimulator needs beyond the schema: identifier names
(^[a-zA-Z][a-zA-Z0-9_]*$) for the SSD, its systems and components, and its fixed-step master
annotation (org.openmodelica) with the FMUs' step. Missing .ssp files fail."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

import fmu_harness as H

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
OMS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
IDENT = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*$")
SSPS = ["ClosedLoop-Dafc.ssp", "ClosedLoop-Mfpic.ssp"]


def schema(name: str):
    from lxml import etree

    import fmpy

    path = Path(fmpy.__file__).parent / "ssp" / "schema" / name
    assert path.is_file(), f"{path} missing (the pinned fmpy ships the SSP 1.0 schemas)"
    return etree.XMLSchema(etree.parse(str(path)))


def ssp_path(name: str) -> Path:
    path = H.fmu_dir_from_env() / name
    assert path.is_file(), f"{path} missing: build the FMUs and SSPs first (build-fmu)"
    return path


@pytest.mark.parametrize("name", SSPS)
def test_ssd_and_ssv_files_validate_against_the_ssp_1_0_schemas(name):
    from lxml import etree

    with zipfile.ZipFile(ssp_path(name)) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        ssvs = {n: etree.fromstring(z.read(n)) for n in z.namelist() if n.endswith(".ssv")}
    validator = schema("SystemStructureDescription.xsd")
    assert validator.validate(ssd), "\n".join(str(e) for e in validator.error_log)
    if ssvs:
        ssv_schema = schema("SystemStructureParameterValues.xsd")
        for n, doc in ssvs.items():
            assert ssv_schema.validate(doc), f"{n}: " + "\n".join(str(e) for e in ssv_schema.error_log)


def test_the_schema_check_can_fail():
    """A name-less system is invalid SSP 1.0: the validator used above does reject documents."""
    from lxml import etree

    with zipfile.ZipFile(ssp_path(SSPS[0])) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    del ssd.find(f"{{{SSD}}}System").attrib["name"]
    assert not schema("SystemStructureDescription.xsd").validate(ssd)


@pytest.mark.parametrize("name", SSPS)
def test_names_are_identifiers_and_omsimulator_has_its_master(name):
    from lxml import etree

    with zipfile.ZipFile(ssp_path(name)) as z:
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
    named = [ssd] + ssd.findall(f".//{{{SSD}}}System") + ssd.findall(f".//{{{SSD}}}Component")
    assert len(named) == 1 + 1 + 3
    for element in named:
        assert IDENT.match(element.get("name")), f"{etree.QName(element).localname} {element.get('name')!r}"
    system = ssd.find(f"{{{SSD}}}System")
    [annotation] = system.findall(f"{{{SSD}}}Annotations/{{{SSC}}}Annotation")
    assert annotation.get("type") == "org.openmodelica"
    [master] = annotation.findall(f"{{{OMS}}}Annotations/{{{OMS}}}SimulationInformation/{{{OMS}}}FixedStepMaster")
    assert master.get("description") == "oms-ma"
    [osp] = ssd.findall(f"{{{SSD}}}DefaultExperiment//{{{OSP}}}FixedStepAlgorithm")
    assert float(master.get("stepSize")) == float(osp.get("baseStepSize")) > 0
