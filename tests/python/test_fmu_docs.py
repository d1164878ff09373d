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
