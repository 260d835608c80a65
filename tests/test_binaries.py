"""Static checks of every binary of every .fmu in dist/ (linux64, win64, darwin64), read
out of the archives as shipped: exactly the 44 FMI 2.0 functions exported (the extra
`smafmu_model_description` is only in development builds, see fmi2/src/export.rs), the
GUID of the archive's modelDescription.xml baked in, stripped, and what each binary needs
from its system: glibc symbol versions up to 2.17 on Linux, only DLLs that Windows 10
ships on Windows, only libSystem on macOS (whose arm64 slice must carry a valid ad-hoc
signature, or macOS refuses to load it)."""

from __future__ import annotations

import hashlib
import re
import shutil
import struct
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

from fmu import ALL_FMUS

IDS = [p.stem for p in ALL_FMUS]
PLATFORMS = {"linux64": "so", "win64": "dll", "darwin64": "dylib"}

# FMI 2.0: the common functions, Model Exchange's and Co-Simulation's (FMI 2.0.x §2.1, §3.2, §4.2).
FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
    "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep",
    "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
}
assert len(FMI2_FUNCTIONS) == 44

GLIBC_CEILING = (2, 17)
# Shared objects of glibc 2.17 that a binary may need (zig links its own unwinder: no libgcc_s).
LINUX_LIBS = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2",
              "librt.so.1"}
# System DLLs that every Windows 10 ships: no libgcc_s_seh-1.dll or libwinpthread-1.dll (rustc
# links those statically), no C++ runtime. ProcessPrng (bcryptprimitives) is Windows 10's.
WINDOWS_DLLS = {"kernel32.dll", "ntdll.dll", "msvcrt.dll", "bcryptprimitives.dll",
                "api-ms-win-core-synch-l1-2-0.dll", "userenv.dll", "ws2_32.dll", "advapi32.dll"}
DARWIN_LIBS = {"/usr/lib/libSystem.B.dylib"}
DARWIN_ARCHS = {"x86_64", "arm64"}


def tool(*names):
    for n in names:
        if shutil.which(n):
            return n
    pytest.fail(f"none of {names} is installed: run bash packaging/setup-cross.sh")


def run(*cmd) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope="module")
def binaries(tmp_path_factory):
    """{(fmu id, platform): (path, guid)} for every binary in every .fmu."""
    out = {}
    for fmu in ALL_FMUS:
        md = read_model_description(str(fmu))
        with zipfile.ZipFile(fmu) as z:
            for name in z.namelist():
                m = re.fullmatch(r"binaries/([^/]+)/([^/]+)", name)
                if not m:
                    continue
                d = tmp_path_factory.mktemp(f"{fmu.stem}-{m[1]}")
                p = d / m[2]
                p.write_bytes(z.read(name))
                out[(fmu.stem, m[1])] = (p, md.guid, md.coSimulation.modelIdentifier)
    return out


def one(binaries, fmu, platform):
    key = (fmu.stem, platform)
    assert key in binaries, f"{fmu.name} has no binaries/{platform}"
    return binaries[key]


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_every_fmu_ships_every_platform(fmu):
    md = read_model_description(str(fmu))
    names = set(zipfile.ZipFile(fmu).namelist())
    bins = {n for n in names if n.startswith("binaries/")}
    want = {f"binaries/{p}/{md.coSimulation.modelIdentifier}.{e}" for p, e in PLATFORMS.items()}
    assert bins == want


@pytest.mark.parametrize("platform", PLATFORMS)
@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_the_binary_checks_the_guid_of_its_model_description(binaries, fmu, platform):
    path, guid, _ = one(binaries, fmu, platform)
    data = path.read_bytes()
    assert guid.encode() in data, "the GUID is baked in at build time (fmi2 feature baked-guid)"
    assert b"<fmiModelDescription" not in data, "no XML generator and no XML in a shipped binary"


# ---------------------------------------------------------------- linux64 (ELF)

@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_linux64_exports_exactly_the_fmi2_functions(binaries, fmu):
    path, _, _ = one(binaries, fmu, "linux64")
    syms = {line.split()[-1] for line in run("nm", "-D", "--defined-only", str(path)).splitlines()}
    assert syms == FMI2_FUNCTIONS


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_linux64_needs_nothing_newer_than_glibc_2_17(binaries, fmu):
    path, _, _ = one(binaries, fmu, "linux64")
    versions = set(re.findall(r"GLIBC_(\d+)\.(\d+)(?:\.\d+)?", run("objdump", "-T", str(path))))
    assert versions, "the binary links glibc"
    newest = max((int(a), int(b)) for a, b in versions)
    assert newest <= GLIBC_CEILING, f"needs GLIBC_{newest[0]}.{newest[1]}"
    assert not re.search(r"\b(GCC|GLIBCXX|CXXABI)_\d", run("objdump", "-T", str(path)))
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", run("readelf", "-d", str(path))))
    assert needed <= LINUX_LIBS, needed - LINUX_LIBS


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_linux64_is_stripped(binaries, fmu):
    path, _, _ = one(binaries, fmu, "linux64")
    sections = run("readelf", "-S", "-W", str(path))
    assert ".symtab" not in sections and ".debug_" not in sections
    assert "ELF64" in run("readelf", "-h", str(path)) and "X86-64" in run("readelf", "-h", str(path))


# ---------------------------------------------------------------- win64 (PE32+)

def pe(path) -> str:
    return run(tool("x86_64-w64-mingw32-objdump"), "-p", str(path))


def pe_exports(dump: str) -> set[str]:
    table = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    return {line.split()[-1] for line in table.splitlines() if line.strip().startswith("[")}


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_win64_exports_exactly_the_fmi2_functions(binaries, fmu):
    path, _, _ = one(binaries, fmu, "win64")
    dump = pe(path)
    assert "file format pei-x86-64" in dump
    assert pe_exports(dump) == FMI2_FUNCTIONS


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_win64_imports_only_dlls_windows_10_ships(binaries, fmu):
    path, _, _ = one(binaries, fmu, "win64")
    dlls = {d.lower() for d in re.findall(r"DLL Name: (\S+)", pe(path))}
    assert "kernel32.dll" in dlls
    assert dlls <= WINDOWS_DLLS, dlls - WINDOWS_DLLS


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_win64_is_stripped_and_has_no_timestamp(binaries, fmu):
    path, _, _ = one(binaries, fmu, "win64")
    dump = pe(path)
    assert "symbols stripped" in dump and "debugging information removed" in dump
    assert "HAS_SYMS" not in run(tool("x86_64-w64-mingw32-objdump"), "-f", str(path))
    assert re.search(r"Time/Date\s+Thu Jan  1 00:00:00 1970", dump), "the link time is in the PE header"
    assert ".debug_" not in run(tool("x86_64-w64-mingw32-objdump"), "-h", str(path))


# ---------------------------------------------------------------- darwin64 (universal Mach-O)

def macho(*args) -> str:
    return run(tool("llvm-objdump", "llvm-objdump-14"), "--macho", *args)


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_darwin64_is_universal_x86_64_and_arm64(binaries, fmu):
    path, _, _ = one(binaries, fmu, "darwin64")
    info = run(tool("llvm-lipo", "llvm-lipo-14"), "-info", str(path))
    assert set(info.rsplit(":", 1)[1].split()) == DARWIN_ARCHS


@pytest.mark.parametrize("arch", sorted(DARWIN_ARCHS))
@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_darwin64_exports_exactly_the_fmi2_functions(binaries, fmu, arch):
    path, _, id_ = one(binaries, fmu, "darwin64")
    trie = macho("--exports-trie", f"--arch={arch}", str(path))
    syms = {m[1] for m in re.finditer(r"^0x[0-9A-Fa-f]+\s+_(\w+)", trie, re.M)}
    assert syms == FMI2_FUNCTIONS
    ident = macho("--dylib-id", f"--arch={arch}", str(path)).splitlines()[-1].strip()
    assert ident == f"@rpath/{id_}.dylib", "the install name does not name the build folder"
    used = {line.split()[0] for line in macho("--dylibs-used", f"--arch={arch}", str(path)).splitlines()[1:]}
    used.discard(ident)  # llvm-objdump lists the library's own name too
    assert used <= DARWIN_LIBS, used - DARWIN_LIBS
    symtab = macho("--syms", f"--arch={arch}", str(path))
    local = [line for line in symtab.splitlines()[1:] if " l " in line]
    assert not local, f"not stripped: {len(local)} local symbols"


def fat_slices(data: bytes):
    """(cpu type name, slice bytes) of a universal Mach-O."""
    assert struct.unpack(">I", data[:4])[0] == 0xCAFEBABE, "not a universal binary"
    for i in range(struct.unpack(">I", data[4:8])[0]):
        cpu, _, off, size, _ = struct.unpack(">iiIII", data[8 + 20 * i:28 + 20 * i])
        yield {0x01000007: "x86_64", 0x0100000C: "arm64"}.get(cpu, hex(cpu)), data[off:off + size]


def code_signature_pages(s: bytes):
    """(checked pages, pages whose SHA-256 does not match) of a slice's ad-hoc signature."""
    ncmds = struct.unpack("<I", s[16:20])[0]
    p, sig = 32, None
    for _ in range(ncmds):
        cmd, size = struct.unpack("<II", s[p:p + 8])
        if cmd == 0x1D:  # LC_CODE_SIGNATURE
            sig = struct.unpack("<II", s[p + 8:p + 16])[0]
        p += size
    if sig is None:
        return None
    count = struct.unpack(">I", s[sig + 8:sig + 12])[0]
    for i in range(count):
        typ, boff = struct.unpack(">II", s[sig + 12 + 8 * i:sig + 20 + 8 * i])
        if typ != 0:  # the CodeDirectory
            continue
        cd = s[sig + boff:]
        hashoff, _, _, ncode, limit, hsize, htype, _, pshift = struct.unpack(">IIIIIBBBB", cd[16:40])
        assert htype == 2 and hsize == 32, "SHA-256 page hashes"
        psz = 1 << pshift
        bad = sum(hashlib.sha256(s[k * psz:min((k + 1) * psz, limit)]).digest()
                  != cd[hashoff + k * hsize:hashoff + (k + 1) * hsize] for k in range(ncode))
        return ncode, bad
    return None


@pytest.mark.parametrize("fmu", ALL_FMUS, ids=IDS)
def test_darwin64_arm64_slice_has_a_valid_ad_hoc_signature(binaries, fmu):
    path, _, _ = one(binaries, fmu, "darwin64")
    slices = dict(fat_slices(path.read_bytes()))
    checked = code_signature_pages(slices["arm64"])
    assert checked is not None, "arm64 code must be signed (ad hoc) to load on macOS"
    pages, bad = checked
    assert pages > 0 and bad == 0, f"{bad} of {pages} page hashes do not match"
