"""The binaries of every platform in the FMUs build-fmu writes, checked from this Linux machine.

- Each packaged library is byte-identical to the one the build just left in target/ (the FMUs
  carry this checkout's code, not another's).
- linux64: needs GLIBC <= 2.17 (when cross-built with cargo-zigbuild), only libc/libm/libpthread/
  libdl/ld-linux (no libgcc_s), exports exactly the FMI 2.0 co-simulation functions.
- win64: PE exports exactly the fmi2* functions, imports only Windows system DLLs; under wine64 a
  small C master (tests/wine/cosim_master.c, cross-compiled with mingw) instantiates the Plant with
  every Windows form of the resource URI, and runs Trajectory -> Dafc -> Plant (wired by
  ClosedLoop-Dafc.ssp) for the full 15 s;
  the same C master built for Linux runs the linux64 binaries of the same FMUs, and the recorded
  outputs must agree bit for bit. Rust's std imports ProcessPrng from bcryptprimitives.dll
  (Windows 10+), which wine 8 lacks: a test-only stand-in (tests/wine/bcryptprimitives.c) is
  built into target/wine-test/ and found through WINEPATH; it is never packaged.
- darwin64 (universal x86_64 + arm64) and aarch64-darwin (arm64): exports (llvm-nm), load commands
  (only libSystem), minimum OS 10.12 / 11.0, the arm64 ad-hoc signature's page hashes recomputed
  from the file (macho.py), both slices of the universal file; macOS itself is not available here.

FJR_EXPECT_PLATFORMS (comma-separated FMI folders, e.g. the test set-up's
"linux64,win64,darwin64,aarch64-darwin") makes a missing platform a failure; without it, the
platforms the FMUs carry are checked and the others skipped. Missing FMUs fail.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fmu_harness as H
from fmi3_names import FMI3_FUNCTIONS
import macho

REPO = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
if not TARGET.is_absolute():
    TARGET = REPO / TARGET
FMUS = {"Trajectory": "fmu-trajectory", "Plant": "fmu-plant", "Dafc": "fmu-dafc", "Mfpic": "fmu-mfpic"}
EXT = {"linux64": "so", "win64": "dll", "darwin64": "dylib", "aarch64-darwin": "dylib"}
EXPECTED = [p for p in os.environ.get("FJR_EXPECT_PLATFORMS", "").split(",") if p]
# Every library exports exactly the FMI 2.0 co-simulation functions and the FMI 3.0 function list
# (one binary serves Plant.fmu and Plant-fmi3.fmu).
EXPORTS = set(H.FMI2_CS_FUNCTIONS) | set(FMI3_FUNCTIONS)
LINUX_SYSTEM_LIBS = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2"}
WINDOWS_SYSTEM_DLLS = {
    "kernel32.dll", "ntdll.dll", "msvcrt.dll", "ws2_32.dll", "userenv.dll", "advapi32.dll",
    "bcryptprimitives.dll", "api-ms-win-core-synch-l1-2-0.dll", "bcrypt.dll", "shell32.dll", "ole32.dll",
}  # fmt: skip
STOP = 15.0


def fmu_path(model_identifier: str) -> Path:
    path = H.fmu_dir_from_env() / f"{model_identifier}.fmu"
    assert path.is_file(), f"{path} missing: build the FMUs first (cargo run --release -p build-fmu)"
    return path


def platforms_in(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        found = {}
        for name in z.namelist():
            m = re.fullmatch(r"binaries/([^/]+)/([^/]+)", name)
            if m:
                found[m.group(1)] = z.read(name)
                assert m.group(2) == f"{fmu.stem}.{EXT.get(m.group(1), '?')}", name
        return found


def library_or_skip(model_identifier: str, platform: str) -> bytes:
    binaries = platforms_in(fmu_path(model_identifier))
    if platform not in binaries:
        assert platform not in EXPECTED, f"{model_identifier}.fmu has no binaries/{platform}"
        pytest.skip(f"{model_identifier}.fmu carries no {platform} binary")
    return binaries[platform]


def tool(*names: str) -> str | None:
    for name in names:
        found = shutil.which(name)
        if found:
            return found
        for folder in ("/usr/lib/llvm-14/bin", "/usr/lib/wine"):
            candidate = Path(folder) / name
            if candidate.is_file():
                return str(candidate)
    return None


def need(*names: str) -> str:
    found = tool(*names)
    if found is None:
        if EXPECTED:
            pytest.fail(f"{names[0]} not found (scripts/setup-cross.sh installs it)")
        pytest.skip(f"{names[0]} not found")
    return found


def built(crate: str, platform: str, model: str) -> list[Path]:
    """Where a build of this checkout leaves the library packaged under `platform` (the macOS
    ones per model identifier: their install name carries it)."""
    stem = crate.replace("-", "_")
    return {
        "linux64": [TARGET / "release" / f"lib{stem}.so", TARGET / "x86_64-unknown-linux-gnu/release" / f"lib{stem}.so"],
        "win64": [TARGET / "x86_64-pc-windows-gnu/release" / f"{stem}.dll"],
        "darwin64": [TARGET / "darwin-universal" / model / f"lib{stem}.dylib"],
        "aarch64-darwin": [TARGET / "darwin-arm64" / model / f"lib{stem}.dylib"],
    }[platform]  # fmt: skip


# ---------------------------------------------------------------------------------------------
# every platform, and this checkout's code
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", FMUS)
def test_the_expected_platforms_are_packaged(model):
    binaries = platforms_in(fmu_path(model))
    missing = sorted(set(EXPECTED) - set(binaries))
    assert not missing, f"{model}.fmu lacks {missing} (has {sorted(binaries)})"
    assert binaries, f"{model}.fmu has no binaries at all"


@pytest.mark.parametrize("model", FMUS)
def test_each_packaged_library_is_the_one_just_built(model):
    for platform, data in platforms_in(fmu_path(model)).items():
        candidates = [p for p in built(FMUS[model], platform, model) if p.is_file()]
        assert candidates, f"{model}: no build output for {platform} in {TARGET}"
        assert any(p.read_bytes() == data for p in candidates), (
            f"{model}.fmu binaries/{platform} is none of {[str(p) for p in candidates]}: "
            "it was not built from this checkout"
        )


# ---------------------------------------------------------------------------------------------
# linux64
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", FMUS)
def test_linux64_needs_glibc_2_17_and_system_libraries_only(model, tmp_path):
    data = library_or_skip(model, "linux64")
    so = tmp_path / f"{model}.so"
    so.write_bytes(data)
    versions = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
    glibc = sorted({tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", versions)})
    needed = set(re.findall(r"NEEDED\s+(\S+)", subprocess.run(["objdump", "-p", str(so)], capture_output=True, text=True, check=True).stdout))  # fmt: skip
    assert needed <= LINUX_SYSTEM_LIBS, f"unexpected libraries: {sorted(needed - LINUX_SYSTEM_LIBS)}"
    zig = (TARGET / "x86_64-unknown-linux-gnu/release" / f"lib{FMUS[model].replace('-', '_')}.so")
    if "linux64" in EXPECTED or (zig.is_file() and zig.read_bytes() == data):
        assert glibc and glibc[-1] <= (2, 17), f"needs GLIBC_{'.'.join(map(str, glibc[-1]))}"
    else:
        pytest.skip(f"the host build (needs GLIBC {glibc[-1]}), not the glibc 2.17 cross build")


# ---------------------------------------------------------------------------------------------
# win64
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", FMUS)
def test_win64_exports_and_imports(model, tmp_path):
    data = library_or_skip(model, "win64")
    objdump = need("x86_64-w64-mingw32-objdump", "llvm-objdump")
    dll = tmp_path / f"{model}.dll"
    dll.write_bytes(data)
    text = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    imports = {m.lower() for m in re.findall(r"DLL Name: (\S+)", text)}
    assert imports and imports <= WINDOWS_SYSTEM_DLLS, f"non-system imports: {sorted(imports - WINDOWS_SYSTEM_DLLS)}"
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1]
    exports = set(re.findall(r"\]\s+(\w+)", table.split("\n\n", 1)[0]))
    assert exports == EXPORTS, f"extra {sorted(exports - EXPORTS)}, missing {sorted(EXPORTS - exports)}"


class Wine:
    """wine64 with a prefix under target/ and the test-only ProcessPrng stand-in on WINEPATH."""

    def __init__(self, work: Path):
        self.wine = need("wine64")
        gcc = need("x86_64-w64-mingw32-gcc")
        self.dir = work
        src = REPO / "tests" / "wine"
        subprocess.run([gcc, "-O2", "-Wall", "-Werror", "-shared", "-o", str(work / "bcryptprimitives.dll"),
                        str(src / "bcryptprimitives.c"), "-ladvapi32"], check=True)  # fmt: skip
        subprocess.run([gcc, "-O2", "-Wall", "-Werror", "-o", str(work / "cosim_master.exe"), str(src / "cosim_master.c")], check=True)  # fmt: skip
        subprocess.run(["cc", "-O2", "-Wall", "-Werror", "-o", str(work / "cosim_master"), str(src / "cosim_master.c"), "-ldl"], check=True)  # fmt: skip
        self.env = dict(os.environ, WINEPREFIX=str(TARGET / "wine-prefix"), WINEDEBUG="-all", WINEPATH=windows_path(work))

    def run(self, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
        return subprocess.run([self.wine, str(self.dir / "cosim_master.exe"), *args], env=self.env,
                              capture_output=True, text=True, timeout=timeout)  # fmt: skip


def windows_path(path: Path) -> str:
    """The wine path of a Linux path (drive Z: is /)."""
    return "Z:" + str(path.resolve()).replace("/", "\\")


def windows_uri(path: Path) -> str:
    """The resource URI a Windows master writes: file:///Z:/... with percent-encoding."""
    from urllib.parse import quote

    return "file:///Z:" + quote(str(path.resolve()))


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    """Trajectory, Dafc and Plant unzipped under a folder whose name has a space (%20 in URIs)."""
    root = tmp_path_factory.mktemp("platforms") / "fmu dir"
    dirs = {}
    for model in ("Trajectory", "Dafc", "Plant"):
        dirs[model] = H.extract(fmu_path(model), root / model)
    return dirs


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    for model in ("Trajectory", "Dafc", "Plant"):
        library_or_skip(model, "win64")
    work = TARGET / "wine-test"
    work.mkdir(parents=True, exist_ok=True)
    return Wine(work)


def test_the_processprng_stand_in_is_never_packaged():
    for model in FMUS:
        with zipfile.ZipFile(fmu_path(model)) as z:
            assert not [n for n in z.namelist() if "bcryptprimitives" in n.lower()], model


def test_windows_resource_uris_resolve_under_wine(wine, unpacked):
    plant = unpacked["Plant"]
    dll = windows_path(plant / "binaries" / "win64" / "Plant.dll")
    guid = H.read_model_info(plant).guid
    resources = plant / "resources"
    uri = windows_uri(resources)
    assert "%20" in uri
    forms = [
        uri,  # file:///Z:/...
        uri.replace("file:///", "file:/", 1),
        uri.replace("file:///", "file://localhost/", 1),
        uri.replace("Z:", "Z|", 1),
        uri.replace("/", "\\").replace("file:\\\\\\", "file:///", 1),  # backslashes after the drive
    ]
    for form in forms:
        p = wine.run("uri", dll, guid, form)
        assert p.returncode == 0, f"{form}: {p.stdout}{p.stderr}"
    # a folder without robot.toml: instantiation must fail, so the successes above are real
    p = wine.run("uri", dll, guid, windows_uri(plant / "binaries"))
    assert p.returncode != 0 and "robot.toml" in p.stderr, p.stderr


def write_plan(path: Path, unpacked: dict[str, Path], platform: str, steps: int) -> list[str]:
    """The loop Trajectory -> Dafc -> Plant as ClosedLoop-Dafc.ssp wires it (fjrobot.ssp, the
    masters' own reading), for cosim_master."""
    from fjrobot.ssp import loop_connections
    from fjrobot.wiring import ModelDesc

    order = [("trajectory", "Trajectory"), ("controller", "Dafc"), ("plant", "Plant")]
    descs = {role: ModelDesc(fmu_path(model), role) for role, model in order}
    index = {role: i for i, (role, _) in enumerate(order)}
    connections = loop_connections(H.fmu_dir_from_env() / "ClosedLoop-Dafc.ssp", descs)
    record = [("plant", n) for n in descs["plant"].names("output")] + [("controller", n) for n in descs["controller"].names("output") if n.startswith("v[")]  # fmt: skip
    h = descs["controller"].md.defaultExperiment.stepSize
    lines = [f"fmus {len(order)}"]
    for role, model in order:
        d = unpacked[model]
        library = d / "binaries" / platform / f"{model}.{EXT[platform]}"
        if platform == "win64":
            lines += [windows_path(library), role, H.read_model_info(d).guid, windows_uri(d / "resources")]
        else:
            lines += [str(library), role, H.read_model_info(d).guid, (d / "resources").resolve().as_uri()]
    lines += [f"step {float(h)!r}", f"steps {steps}", f"stop {STOP!r}", f"connections {len(connections)}"]
    lines += [f"{index[s]} {descs[s].vr(sn)} {index[d]} {descs[d].vr(dn)}" for s, sn, d, dn in connections]
    lines += [f"record {len(record)}"] + [f"{index[r]} {descs[r].vr(n)}" for r, n in record]
    path.write_text("\n".join(lines) + "\n")
    return [f"{r}.{n}" for r, n in record]


def test_win64_closed_loop_under_wine_is_bit_identical_to_linux64(wine, unpacked, tmp_path):
    for model in ("Trajectory", "Dafc", "Plant"):
        library_or_skip(model, "linux64")
    from fjrobot.wiring import ModelDesc

    h = ModelDesc(fmu_path("Dafc"), "controller").md.defaultExperiment.stepSize
    steps = round(STOP / float(h))
    results = {}
    for platform in ("linux64", "win64"):
        plan, out = tmp_path / f"{platform}.plan", tmp_path / f"{platform}.bin"
        names = write_plan(plan, unpacked, platform, steps)
        if platform == "win64":
            p = wine.run("run", windows_path(plan), windows_path(out), timeout=900)
        else:
            p = subprocess.run([str(wine.dir / "cosim_master"), "run", str(plan), str(out)], capture_output=True, text=True, timeout=900)  # fmt: skip
        assert p.returncode == 0, f"{platform}: {p.stdout}{p.stderr[-2000:]}"
        results[platform] = np.fromfile(out, dtype="<f8").reshape(steps, len(names))
    linux, windows = results["linux64"], results["win64"]
    assert np.isfinite(linux).all() and np.abs(linux).max() > 0
    differ = linux.view(np.uint64) != windows.view(np.uint64)
    if differ.any():
        k, j = np.argwhere(differ)[0]
        worst = np.abs(linux - windows).max(axis=0)
        pytest.fail(
            f"{differ.sum()} of {differ.size} values differ; first at t = {(k + 1) * h} s in {names[j]} "
            f"({linux[k, j]!r} vs {windows[k, j]!r}); largest differences: "
            + ", ".join(f"{names[i]} {worst[i]:.3g}" for i in np.argsort(worst)[::-1][:4])
        )


# ---------------------------------------------------------------------------------------------
# darwin64 and aarch64-darwin
# ---------------------------------------------------------------------------------------------


def check_slice(s: macho.Slice, model: str, cpu: str) -> None:
    assert s.cpu == cpu
    assert s.filetype == macho.MH_DYLIB
    assert s.dylibs == ["/usr/lib/libSystem.B.dylib"], s.dylibs
    assert s.minimum_os == {"x86_64": "10.12", "arm64": "11.0"}[cpu], s.minimum_os
    if cpu == "arm64":  # Apple silicon runs signed code only; the linker signs ad hoc
        sig = s.signature
        assert sig is not None, f"{model} arm64: no code signature"
        assert sig.flags & macho.CS_ADHOC, f"{model}: not an ad-hoc signature ({sig.flags:#x})"
        assert sig.hash_type == macho.CS_HASHTYPE_SHA256 and sig.page_size == 4096
        assert sig.code_limit == s.signature_offset, "the signature must cover everything before it"
        assert len(sig.code_slots) == -(-sig.code_limit // sig.page_size)
        assert s.page_hash_mismatches() == [], f"{model} arm64: page hashes do not match the code"


def darwin_exports(path: Path, cpu: str) -> set[str]:
    nm = need("llvm-nm", "llvm-nm-14")
    p = subprocess.run([nm, "--extern-only", "--defined-only", "--arch", cpu, str(path)], capture_output=True, text=True, check=True)  # fmt: skip
    return {line.split()[-1] for line in p.stdout.splitlines() if line.strip() and not line.endswith(":")}


@pytest.mark.parametrize("model", FMUS)
@pytest.mark.parametrize("platform", ["darwin64", "aarch64-darwin"])
def test_darwin_binaries(model, platform, tmp_path):
    data = library_or_skip(model, platform)
    slices = macho.parse(data)
    cpus = ["x86_64", "arm64"] if platform == "darwin64" else ["arm64"]
    assert sorted(s.cpu for s in slices) == sorted(cpus), f"{platform}: slices {[s.cpu for s in slices]}"
    dylib = tmp_path / f"{model}.dylib"
    dylib.write_bytes(data)
    for s in slices:
        check_slice(s, model, s.cpu)
        assert s.install_name == f"@rpath/{model}.dylib", s.install_name
        exports = darwin_exports(dylib, s.cpu)
        assert exports == {"_" + f for f in EXPORTS}, sorted(exports ^ {"_" + f for f in EXPORTS})


@pytest.mark.parametrize("model", FMUS)
def test_the_universal_arm64_slice_is_the_aarch64_darwin_binary(model):
    universal = library_or_skip(model, "darwin64")
    arm64 = library_or_skip(model, "aarch64-darwin")
    [slice_] = [s for s in macho.parse(universal) if s.cpu == "arm64"]
    assert slice_.data == arm64


FMI3_TUPLES = {"linux64": "x86_64-linux", "win64": "x86_64-windows", "darwin64": "x86_64-darwin",
               "aarch64-darwin": "aarch64-darwin"}


@pytest.mark.parametrize("model", FMUS)
def test_the_fmi3_fmu_carries_the_same_libraries_under_fmi3_platform_tuples(model):
    """<Model>-fmi3.fmu holds, for every platform of <Model>.fmu, the same library bytes in the
    FMI 3.0 folder of that platform (binaries/<arch>-<os>/)."""
    fmi2 = platforms_in(fmu_path(model))
    path = H.fmu_dir_from_env() / f"{model}-fmi3.fmu"
    assert path.is_file(), f"{path} missing"
    with zipfile.ZipFile(path) as z:
        fmi3 = {name.split("/")[1]: z.read(name) for name in z.namelist()
                if name.startswith("binaries/") and not name.endswith("/")}
    assert set(fmi3) == {FMI3_TUPLES[p] for p in fmi2}, sorted(fmi3)
    for platform, data in fmi2.items():
        assert fmi3[FMI3_TUPLES[platform]] == data, f"{model}-fmi3.fmu {FMI3_TUPLES[platform]} differs from {platform}"
    for platform in EXPECTED:
        assert FMI3_TUPLES[platform] in fmi3, f"{model}-fmi3.fmu has no binaries/{FMI3_TUPLES[platform]}"
