"""Build HandMechanics.fmu (PythonFMU) reproducibly.

    python tests/foreign/build_mechanics.py OUT_DIR      -> OUT_DIR/HandMechanics.fmu, prints its sha256

PythonFMU writes a random uuid1 GUID and the build time into modelDescription.xml and zips
in file-system order with the files' own timestamps. Here:
  * the GUID is set by the slave itself (hand_mechanics.source_guid: a hash of the slave's
    source and of the PythonFMU version) and the slave's to_xml leaves out
    generationDateAndTime, so the modelDescription depends on the sources only. The PythonFMU
    binary does not check the GUID (fmi2Instantiate accepts any), and the instance reports
    the same GUID as the modelDescription;
  * the archive PythonFMU wrote is re-zipped with its entries sorted by name, timestamps
    1980-01-01 00:00, mode 0644, deflate level 9.
Run it as its own process (the test does): PythonFMU's builder imports the slave module
by name, which must not shadow the module the FMU later loads from its resources.
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "hand_mechanics.py"
NAME = "HandMechanics"
FIXED_TIME = (1980, 1, 1, 0, 0, 0)


def normalize(src: Path, dest: Path) -> None:
    """Re-zip src into dest deterministically."""
    with zipfile.ZipFile(src) as z:
        entries = sorted((i.filename, z.read(i)) for i in z.infolist() if not i.is_dir())
    with zipfile.ZipFile(dest, "w") as out:
        for name, data in entries:
            info = zipfile.ZipInfo(name, date_time=FIXED_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix, so that the mode bits below are what they say
            info.external_attr = 0o100644 << 16
            out.writestr(info, data, compresslevel=9)


def build(out_dir) -> Path:
    from pythonfmu import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dest = out_dir / f"{NAME}.fmu"
    with tempfile.TemporaryDirectory(prefix="hand_mechanics_") as tmp:
        raw = FmuBuilder.build_FMU(
            SCRIPT,
            dest=Path(tmp),
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
        normalize(Path(raw), dest)
    return dest


def sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(f"usage: {sys.argv[0]} OUT_DIR")
    fmu = build(sys.argv[1])
    print(f"{sha256(fmu)}  {fmu}")
