"""What a tool's user reads in each FMU: the model description's author/copyright/license, the
icon model.png and documentation/index.html (a row per variable of the model description, with
its unit and start value, the model's equations, a reference figure for the paper's SCARA)."""

from __future__ import annotations

import io
import re
import zipfile

import pytest

from fjrobot.cosim import default_fmu_dir

FMU_DIR = default_fmu_dir()
FMUS = ["Trajectory", "Plant", "Dafc", "Mfpic"]


@pytest.mark.parametrize("name", FMUS)
def test_fmu_has_its_licence_icon_and_a_documentation_page(name):
    path = FMU_DIR / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"{path} missing (cargo run --release -p build-fmu)")
    from fmpy import read_model_description
    from PIL import Image

    md = read_model_description(str(path))
    assert md.license == "MIT OR Apache-2.0"
    assert md.copyright.startswith("Copyright (c) 2026 ") and md.author in md.copyright
    assert md.author and md.author != "fjr-fmi project"
    with zipfile.ZipFile(path) as z:
        icon = Image.open(io.BytesIO(z.read("model.png")))
        assert icon.size == (64, 64)
        icon.load()  # decodes: the CRCs and the zlib stream are valid
        html = z.read("documentation/index.html").decode("utf-8")
        assert "documentation/reference.png" in z.namelist()  # the default build is the paper's SCARA
        Image.open(io.BytesIO(z.read("documentation/reference.png"))).load()
    assert f"<title>{md.modelName}</title>" in html
    assert "<h2>The model: equations and conventions</h2>" in html
    rows = re.findall(r"<tr><td><code>([^<]*)</code></td>", html)
    assert rows == [v.name.replace("&", "&amp;") for v in md.modelVariables]
    for v in md.modelVariables:
        if v.type == "Real" and v.unit and v.start is not None:
            row = html[html.index(f"<code>{v.name}</code>"):].split("</tr>", 1)[0]
            assert f">{v.unit}" in row and f"<td>{v.start}</td>" in row, row
            break
    else:
        pytest.fail("no Real variable with a unit and a start value")


@pytest.mark.parametrize("name", FMUS)
def test_the_fmi3_fmu_has_the_icon_and_a_page_that_names_fmi3(name):
    """<Name>-fmi3.fmu carries the same icon (FMI 3.0 §2.5: terminalsAndIcons/icon.png), licence
    and reference figure as <Name>.fmu, and a page whose table has a row per FMI 3.0 variable
    (arrays with their extents, `v[4]`), that says it is FMI 3.0, how its arrays are read and
    written, and names no FMI 2.0 function."""
    path, path2 = FMU_DIR / f"{name}-fmi3.fmu", FMU_DIR / f"{name}.fmu"
    if not (path.is_file() and path2.is_file()):
        pytest.skip(f"{path} or {path2} missing (cargo run --release -p build-fmu)")
    from fmpy import read_model_description
    from PIL import Image

    md = read_model_description(str(path))
    assert md.license == "MIT OR Apache-2.0" and md.copyright.startswith("Copyright (c) 2026 ")
    with zipfile.ZipFile(path) as z, zipfile.ZipFile(path2) as z2:
        assert z.read("terminalsAndIcons/icon.png") == z2.read("model.png")
        Image.open(io.BytesIO(z.read("terminalsAndIcons/icon.png"))).load()
        assert z.read("documentation/reference.png") == z2.read("documentation/reference.png")
        html = z.read("documentation/index.html").decode("utf-8")
        description = z.read("modelDescription.xml").decode("utf-8")
    assert "FMI 3.0 co-simulation" in html and 'src="../terminalsAndIcons/icon.png"' in html
    assert "fmi2" not in html and "fmi2" not in description
    assert "<h2>The model: equations and conventions</h2>" in html
    rows = re.findall(r"<tr><td><code>([^<]*)</code></td>", html)
    expected = [v.name + (f"[{','.join(str(d.start) for d in v.dimensions)}]" if v.dimensions else "")
                for v in md.modelVariables]
    assert rows == expected
    arrays = [r for r, v in zip(rows, md.modelVariables) if v.dimensions]
    if arrays:
        note = html.split("<h2>", 1)[0]  # the paragraph before the first section
        assert "fmi3GetFloat64" in note and "nValues" in note
        assert ", ".join(f"<code>{a}</code>" for a in arrays) in note
    else:
        assert "no array variables" in html
