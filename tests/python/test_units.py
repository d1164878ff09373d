"""Every unit string of every FMU follows the Modelica unit grammar, and angles display in degrees.

The grammar (Modelica Language Specification, section 19.1) is checked here by a recursive-descent
parser written independently of the Rust one in modelDescription/src/units.rs:

    unit             = unit_numerator ["/" unit_denominator]
    unit_numerator   = "1" | unit_factors | "(" unit_expression ")"
    unit_denominator = unit_factor | "(" unit_expression ")"
    unit_factors     = unit_factor ["." unit_factors]
    unit_factor      = unit_operand [unit_exponent]
    unit_exponent    = ["+" | "-"] digits
    unit_operand     = unit_symbol | unit_prefix unit_symbol

An operand must be a known symbol, with or without an SI prefix, so a misspelt unit fails too.
Read from the model descriptions of the FMI 2.0 (<Name>.fmu) and FMI 3.0 (<Name>-fmi3.fmu)
packages in $FJR_FMU_DIR (default target/fmu): the names of `Unit` and `DisplayUnit` definitions and
every `unit` and `displayUnit` attribute. Also: every variable in rad, rad/s or rad/s2 names the
display unit deg, deg/s or deg/s2, which its unit defines with the factor 180/pi.
"""

from __future__ import annotations

import math
import zipfile
import xml.etree.ElementTree as ET

import pytest

from fjrobot.paths import default_fmu_dir

FMU_DIR = default_fmu_dir()
FMUS = sorted(FMU_DIR.glob("*.fmu")) if FMU_DIR.is_dir() else []

SYMBOLS = {
    # SI base and derived units (and the gram, which takes the prefix of the kilogram)
    "g", "m", "s", "A", "K", "mol", "cd", "rad", "sr", "Hz", "N", "Pa", "J", "W", "C", "V", "F",
    "Ohm", "S", "Wb", "T", "H", "lm", "lx", "Bq", "Gy", "Sv", "kat",
    # units Modelica's library uses for display
    "deg", "min", "h", "d", "l", "bar", "rev", "rpm", "degC",
}
PREFIXES = ["da", "Y", "Z", "E", "P", "T", "G", "M", "k", "h", "d", "c", "m", "u", "p", "f", "a", "z", "y"]


class UnitSyntaxError(ValueError):
    pass


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.pos = 0

    def fail(self, what: str):
        raise UnitSyntaxError(f"{self.text!r}: {what} at position {self.pos}")

    def peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def eat(self, char: str) -> bool:
        if self.peek() == char:
            self.pos += 1
            return True
        return False

    def unit_expression(self):
        self.unit_numerator()
        if self.eat("/"):
            self.unit_denominator()

    def unit_numerator(self):
        if self.eat("("):
            self.unit_expression()
            if not self.eat(")"):
                self.fail("expected ')'")
        elif self.peek() == "1":
            self.pos += 1
            if self.peek() not in ("", "/", ")"):
                self.fail("'1' stands alone in a numerator")
        else:
            self.unit_factors()

    def unit_denominator(self):
        if self.eat("("):
            self.unit_expression()
            if not self.eat(")"):
                self.fail("expected ')'")
        else:
            self.unit_factor()

    def unit_factors(self):
        self.unit_factor()
        while self.eat("."):
            self.unit_factor()

    def unit_factor(self):
        self.unit_operand()
        start = self.pos
        if self.peek() in ("+", "-"):
            self.pos += 1
        digits = self.pos
        while self.peek().isdigit():
            self.pos += 1
        if self.pos == digits and digits != start:
            self.fail("a sign without exponent digits")

    def unit_operand(self):
        start = self.pos
        while self.peek().isalpha():
            self.pos += 1
        operand = self.text[start:self.pos]
        if not operand:
            self.fail("expected a unit symbol")
        if operand in SYMBOLS:
            return
        if any(operand.startswith(p) and operand[len(p):] in SYMBOLS for p in PREFIXES):
            return
        self.fail(f"unknown unit symbol {operand!r}")


def parse_unit(text: str) -> None:
    """Raises UnitSyntaxError unless `text` is a unit under Modelica's grammar."""
    parser = _Parser(text)
    parser.unit_expression()
    if parser.pos != len(text):
        parser.fail("unexpected text")


@pytest.mark.parametrize("text", [
    "1", "rad", "deg/s", "m/s2", "kg.m2", "N.m", "N.m.s/rad", "N.m/(rad.s)", "N/(m.s)", "1/s",
    "V.s/rad", "Ohm", "s-1", "m.s+2", "mm", "kN.m", "(N.m)/rad", "rad/s2",
])
def test_the_grammar_accepts_units(text):
    parse_unit(text)


@pytest.mark.parametrize("text", [
    "", "N.m/rad.s", "N/m.s", "m/", "/s", "kgx2", "N..m", "N.m.", "N/(m.s", "(N.m", "m s",
    "furlong", "2", "1.m", "m2.", "s-", "m/s/s", "N·m",
])
def test_the_grammar_rejects_non_units(text):
    with pytest.raises(UnitSyntaxError):
        parse_unit(text)


def _model_description(path) -> ET.Element:
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def _named_elements(root: ET.Element):
    """(name, element) for every element, named by itself or, for FMI 2.0's <Real>, its variable."""
    for parent in root.iter():
        for child in parent:
            yield child.get("name") or parent.get("name") or child.tag, child


def _unit_strings(root: ET.Element):
    """(where, unit) for every unit string in the description."""
    for name, element in _named_elements(root):
        if element.tag in ("Unit", "DisplayUnit"):
            yield element.tag, element.get("name")
        for attribute in ("unit", "displayUnit"):
            if attribute in element.attrib:
                yield f"{name}@{attribute}", element.get(attribute)


def _require_fmus():
    if not FMUS:
        pytest.skip(f"no FMUs in {FMU_DIR} (cargo run --release -p build-fmu -- --out target/fmu)")
    standards = {root.get("fmiVersion")[0] for root in map(_model_description, FMUS)}
    assert standards == {"2", "3"}, f"{FMU_DIR} lacks FMI 2.0 or FMI 3.0 FMUs: {standards}"


def test_every_unit_string_of_every_fmu_follows_the_modelica_grammar():
    _require_fmus()
    bad = []
    checked = 0
    for path in FMUS:
        for where, unit in _unit_strings(_model_description(path)):
            checked += 1
            try:
                parse_unit(unit)
            except UnitSyntaxError as e:
                bad.append(f"{path.name} {where}: {e}")
    assert checked > 0
    assert not bad, "\n".join(bad)


ANGLES = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}


def test_angles_are_displayed_in_degrees():
    _require_fmus()
    problems = []
    angles = 0
    for path in FMUS:
        root = _model_description(path)
        display = {
            (unit.get("name"), shown.get("name")): float(shown.get("factor", "1"))
            for unit in root.iter("Unit")
            for shown in unit.iter("DisplayUnit")
        }
        for name, element in _named_elements(root):
            unit = element.get("unit")
            if unit not in ANGLES:
                continue
            angles += 1
            shown = element.get("displayUnit")
            if shown != ANGLES[unit]:
                problems.append(f"{path.name} {name}: unit {unit}, displayUnit {shown}")
            elif not math.isclose(display.get((unit, shown), math.nan), 180 / math.pi, rel_tol=1e-15):
                problems.append(f"{path.name} {name}: {unit} defines no {shown} with factor 180/pi")
    assert angles > 0, "no angle-valued variable in any FMU"
    assert not problems, "\n".join(problems)
