"""Build CallbackProbe.fmu, the small foreign C FMU of tests/foreign/probe/.

    python tests/foreign/build_probe.py OUT_DIR [--win64]   -> OUT_DIR/CallbackProbe.fmu

linux64 with the system's cc; with --win64 also win64 with mingw-w64's gcc (what
packaging/setup-cross.sh installs). resources/value.txt holds the number the FMU reads
through its resource URI.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent / "probe"
NAME = "CallbackProbe"
VALUE = "42.5"


def build(out_dir, win64: bool = False) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="probe_") as tmp:
        so = Path(tmp) / f"{NAME}.so"
        flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared"]
        subprocess.run(["cc", *flags, "-fPIC", "-fvisibility=hidden", "-o", str(so),
                        str(HERE / "probe.c")], check=True)
        files = {"modelDescription.xml": (HERE / "modelDescription.xml").read_bytes(),
                 f"binaries/linux64/{NAME}.so": so.read_bytes(),
                 "resources/value.txt": VALUE.encode() + b"\n"}
        if win64:
            dll = Path(tmp) / f"{NAME}.dll"
            subprocess.run(["x86_64-w64-mingw32-gcc", *flags, "-static-libgcc", "-o", str(dll),
                            str(HERE / "probe.c")], check=True)
            files[f"binaries/win64/{NAME}.dll"] = dll.read_bytes()
        dest = out_dir / f"{NAME}.fmu"
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in sorted(files.items()):
                z.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), data)
    return dest


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--win64"]
    if len(args) != 1:
        sys.exit(f"usage: {sys.argv[0]} OUT_DIR [--win64]")
    print(build(args[0], "--win64" in sys.argv))
