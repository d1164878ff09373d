"""A small reader of Mach-O files (thin and universal), enough to check the macOS binaries that
build-fmu cross-links on Linux: the slices of a universal file, load commands (dylibs, minimum OS),
and the ad-hoc code signature with its page hashes, verified against the file's own bytes.

Only the parts of the format used here: mach_header_64, fat_header/fat_arch (big-endian), the
load commands LC_ID_DYLIB, LC_LOAD_DYLIB (and the weak/reexport variants), LC_BUILD_VERSION,
LC_VERSION_MIN_MACOSX, LC_CODE_SIGNATURE, and the code-signature SuperBlob with its
CodeDirectory (big-endian, Apple's cs_blobs.h layout).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass, field

FAT_MAGIC = 0xCAFEBABE
MH_MAGIC_64 = 0xFEEDFACF
MH_DYLIB = 6
CPU_TYPE_X86_64 = 0x01000007
CPU_TYPE_ARM64 = 0x0100000C
CPU_NAMES = {CPU_TYPE_X86_64: "x86_64", CPU_TYPE_ARM64: "arm64"}

LC_REQ_DYLD = 0x80000000
LC_LOAD_DYLIB = 0x0C
LC_ID_DYLIB = 0x0D
LC_LOAD_WEAK_DYLIB = 0x18 | LC_REQ_DYLD
LC_REEXPORT_DYLIB = 0x1F | LC_REQ_DYLD
LC_CODE_SIGNATURE = 0x1D
LC_VERSION_MIN_MACOSX = 0x24
LC_BUILD_VERSION = 0x32
PLATFORM_MACOS = 1

CSMAGIC_EMBEDDED_SIGNATURE = 0xFADE0CC0
CSMAGIC_CODEDIRECTORY = 0xFADE0C02
CSSLOT_CODEDIRECTORY = 0
CS_HASHTYPE_SHA256 = 2
CS_ADHOC = 0x2
CS_LINKER_SIGNED = 0x20000


def version(v: int) -> str:
    """A Mach-O xxxx.yy.zz version as text (10.12, 11.0)."""
    major, minor, patch = v >> 16, (v >> 8) & 0xFF, v & 0xFF
    return f"{major}.{minor}" + (f".{patch}" if patch else "")


@dataclass
class Signature:
    flags: int
    hash_type: int
    page_size: int
    code_limit: int
    identifier: str
    code_slots: list[bytes]
    hash_size: int


@dataclass
class Slice:
    cpu: str
    filetype: int
    dylibs: list[str] = field(default_factory=list)
    install_name: str | None = None
    minimum_os: str | None = None
    signature: Signature | None = None
    signature_offset: int = 0
    data: bytes = b""

    def page_hash_mismatches(self) -> list[int]:
        """Pages whose SHA-256 differs from the CodeDirectory's slot (empty: the signature holds)."""
        sig = self.signature
        assert sig is not None, "no code signature"
        bad = []
        for i, expected in enumerate(sig.code_slots):
            page = self.data[i * sig.page_size : min((i + 1) * sig.page_size, sig.code_limit)]
            if hashlib.sha256(page).digest()[: sig.hash_size] != expected:
                bad.append(i)
        return bad


def _parse_signature(blob: bytes) -> Signature:
    magic, _length, count = struct.unpack_from(">III", blob, 0)
    if magic != CSMAGIC_EMBEDDED_SIGNATURE:
        raise ValueError(f"not an embedded signature: {magic:#x}")
    for i in range(count):
        slot, offset = struct.unpack_from(">II", blob, 12 + 8 * i)
        if slot != CSSLOT_CODEDIRECTORY:
            continue
        cd = blob[offset:]
        (cd_magic, _len, _version, flags, hash_offset, ident_offset, _n_special, n_code, code_limit,
         hash_size, hash_type, _platform, page_shift) = struct.unpack_from(">IIIIIIIIIBBBB", cd, 0)  # fmt: skip
        if cd_magic != CSMAGIC_CODEDIRECTORY:
            raise ValueError(f"not a CodeDirectory: {cd_magic:#x}")
        identifier = cd[ident_offset : cd.index(b"\0", ident_offset)].decode()
        slots = [cd[hash_offset + k * hash_size : hash_offset + (k + 1) * hash_size] for k in range(n_code)]
        return Signature(flags, hash_type, 1 << page_shift, code_limit, identifier, slots, hash_size)
    raise ValueError("the signature has no CodeDirectory")


def parse_thin(data: bytes) -> Slice:
    magic, cputype, _sub, filetype, ncmds, _size, _flags, _reserved = struct.unpack_from("<IiiIIIII", data, 0)
    if magic != MH_MAGIC_64:
        raise ValueError(f"not a 64-bit Mach-O file: {magic:#x}")
    s = Slice(cpu=CPU_NAMES.get(cputype & 0xFFFFFFFF, hex(cputype)), filetype=filetype, data=data)
    offset = 32
    for _ in range(ncmds):
        cmd, cmdsize = struct.unpack_from("<II", data, offset)
        if cmd in (LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB, LC_REEXPORT_DYLIB, LC_ID_DYLIB):
            (name_offset,) = struct.unpack_from("<I", data, offset + 8)
            raw = data[offset + name_offset : offset + cmdsize]
            name = raw[: raw.index(b"\0")].decode()
            if cmd == LC_ID_DYLIB:
                s.install_name = name
            else:
                s.dylibs.append(name)
        elif cmd == LC_BUILD_VERSION:
            platform, minos = struct.unpack_from("<II", data, offset + 8)
            if platform == PLATFORM_MACOS:
                s.minimum_os = version(minos)
        elif cmd == LC_VERSION_MIN_MACOSX:
            (minos,) = struct.unpack_from("<I", data, offset + 8)
            s.minimum_os = version(minos)
        elif cmd == LC_CODE_SIGNATURE:
            dataoff, datasize = struct.unpack_from("<II", data, offset + 8)
            s.signature_offset = dataoff
            s.signature = _parse_signature(data[dataoff : dataoff + datasize])
        offset += cmdsize
    return s


def parse(data: bytes) -> list[Slice]:
    """The slices of a thin or universal (fat) Mach-O file."""
    (magic,) = struct.unpack_from(">I", data, 0)
    if magic != FAT_MAGIC:
        return [parse_thin(data)]
    (count,) = struct.unpack_from(">I", data, 4)
    slices = []
    for i in range(count):
        _cpu, _sub, offset, size, _align = struct.unpack_from(">iiIII", data, 8 + 20 * i)
        slices.append(parse_thin(data[offset : offset + size]))
    return slices
