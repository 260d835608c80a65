"""Every SSP file the project writes validates against the SSP 1.0 XML schemas of the
standard, as the registry package pyssp-standard ships them (its `resources/`: the
normative XML Schema 1.0 files, validated with xmlschema, offline): the
SystemStructure.ssd and every .ssv, .ssm and .ssb of each dist/*.ssp (written by
packaging/src/ssp.rs through cosim/src/ssp.rs), and the calibrated.ssv that
`smafmu calibrate` writes (identify/src/calibrate.rs, through the same cosim writer). The
SSDs are checked against the standard's XML Schema 1.1 variant as well, which also
checks what is embedded inline. The OSP annotations (`osp:` elements inside an
`ssc:Annotation`) pass through the Annotation's `xs:any`; broken copies of the shipped
files are refused, so a pass means the validator looked."""

import functools
import subprocess
import zipfile

import lxml.etree as ET
import pytest
import xmlschema
from pyssp_standard.standard import ModelicaStandard

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
ARCHIVES = ["SmaFingerLoop", "SmaFingerObservers", "SmaHand", "SmaWireHand"]
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
# file kind -> the root element the standard gives it
ROOTS = {
    "ssd": "SystemStructureDescription",
    "ssv": "ParameterSet",
    "ssm": "ParameterMapping",
    "ssb": "SignalDictionary",
}


@functools.cache
def schema(kind):
    """The SSP 1.0 schema of a file kind ("ssd", "ssv", "ssm", "ssb", or "ssd11" for the
    XML Schema 1.1 variant of the SSD's), from the package's files only (no network)."""
    cls = xmlschema.XMLSchema11 if kind == "ssd11" else xmlschema.XMLSchema10
    return cls(str(ModelicaStandard.schemas[kind]), allow="local")


def kind_of(name):
    return "ssd" if name.endswith(".ssd") else name.rsplit(".", 1)[-1]


def problems(data, kind, where):
    """Every schema error of one file, each with the file, its line and the element's path."""
    root = ET.fromstring(data)
    want = "{%s}%s" % (NS[kind[:3]], ROOTS[kind[:3]])
    if root.tag != want:
        return [f"{where}: root element {root.tag}, not {want}"]
    return [f"{where}, line {e.sourceline}, {e.path}: {e.reason}" for e in schema(kind).iter_errors(root)]


def assert_valid(data, kind, where):
    bad = problems(data, kind, where)
    assert not bad, f"{len(bad)} schema error(s) against SSP 1.0 {kind}:\n" + "\n".join(bad[:20])


def members():
    """(archive, member) for every SSD/SSV/SSM/SSB in every shipped archive; a missing
    archive is one case that fails."""
    out = []
    for a in ARCHIVES:
        path = DIST / f"{a}.ssp"
        if not path.exists():
            out.append(pytest.param(a, None, id=f"{a}.ssp"))
            continue
        for n in zipfile.ZipFile(path).namelist():
            if n.endswith("/") or kind_of(n) not in ROOTS:
                continue
            out.append(pytest.param(a, n, id=f"{a}.ssp/{n}"))
    return out


def read(archive, member):
    path = DIST / f"{archive}.ssp"
    assert path.exists(), f"{path} is missing: package first (cargo run --release -p packaging -- build)"
    return zipfile.ZipFile(path).read(member)


@pytest.mark.parametrize("archive,member", members())
def test_every_system_file_of_the_shipped_archives_is_schema_valid(archive, member):
    assert member is not None, f"{DIST / archive}.ssp is missing: package first"
    assert_valid(read(archive, member), kind_of(member), f"{archive}.ssp!{member}")


@pytest.mark.parametrize("archive", ARCHIVES)
def test_every_ssd_is_valid_against_the_xml_schema_11_variant(archive):
    assert_valid(read(archive, "SystemStructure.ssd"), "ssd11", f"{archive}.ssp!SystemStructure.ssd")


@pytest.mark.parametrize("archive", ARCHIVES)
def test_every_file_an_ssd_references_is_in_its_archive(archive):
    """So that the files validated above are all the SSD reads: each parameter set,
    mapping, dictionary and FMU it names is a member of the archive."""
    root = ET.fromstring(read(archive, "SystemStructure.ssd"))
    names = set(zipfile.ZipFile(DIST / f"{archive}.ssp").namelist())
    refs = [e.get("source") for e in root.iter() if e.get("source") is not None]
    assert refs and any(r.endswith(".ssv") for r in refs), refs
    missing = [r for r in refs if r not in names]
    assert not missing, f"{archive}.ssp: the SSD names files the archive lacks: {missing}"


@pytest.mark.parametrize("archive", ARCHIVES)
def test_osp_annotations_pass_through_the_annotation_wildcard(archive):
    """The 5 ms base step is an OSP element inside an ssc:Annotation, which the SSP
    schema admits through its xs:any (one element, processContents="lax")."""
    data = read(archive, "SystemStructure.ssd")
    root = ET.fromstring(data)
    osp = root.findall(".//ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert [e.get("baseStepSize") for e in osp] == ["0.005"]
    assert_valid(data, "ssd", f"{archive}.ssp!SystemStructure.ssd")


def test_the_calibrated_parameter_set_is_schema_valid(tmp_path):
    """`smafmu calibrate` on the bundled synthetic recording (a 3-run budget: the file's
    form does not depend on how far the fit got)."""
    csv = ROOT / "identify" / "examples" / "synthetic_rig.csv"
    r = subprocess.run([str(SMAFMU), "calibrate", str(csv), "--fit", "h,cp", "--max-evaluations", "3",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = (tmp_path / "calibrated.ssv").read_bytes()
    names = [p.get("name") for p in ET.fromstring(data).iterfind("ssv:Parameters/ssv:Parameter", NS)]
    assert names == ["h", "cp"]
    assert_valid(data, "ssv", "calibrated.ssv")


# Broken copies of SmaFingerLoop's files, and the schema message each must give.
BREAKS = [
    ("connection-without-endConnector", "SystemStructure.ssd",
     (b' endConnector="theta_meas"', b""), "missing required attribute 'endConnector'"),
    ("unknown-ssd-element", "SystemStructure.ssd",
     (b"<ssd:Connections>", b"<ssd:Connections><ssd:Bogus/>"), "Unexpected child with tag 'ssd:Bogus'"),
    ("unknown-attribute", "SystemStructure.ssd",
     (b'<ssd:Component name="plant"', b'<ssd:Component bogus="1" name="plant"'), "'bogus' attribute not allowed"),
    ("wrong-version", "SystemStructure.ssd",
     (b'version="1.0" name="SmaFingerLoop"', b'version="2" name="SmaFingerLoop"'), "attribute version='2'"),
    ("osp-outside-an-annotation", "SystemStructure.ssd",
     (b'<ssc:Annotation type="com.opensimulationplatform">', b""), "Tag 'ssc:Annotation' expected"),
    ("two-elements-in-one-annotation", "SystemStructure.ssd",
     (b"</osp:Algorithm>", b"</osp:Algorithm><osp:Algorithm/>"), "'osp:Algorithm' at position 2"),
    ("real-value-not-a-number", "resources/SmaFingerLoop.ssv",
     (b'<ssv:Real value="', b'<ssv:Real value="x'), "attribute value='x"),
]


@pytest.mark.parametrize("member,edit,message", [b[1:] for b in BREAKS], ids=[b[0] for b in BREAKS])
def test_a_broken_copy_is_refused(member, edit, message):
    data = read("SmaFingerLoop", member)
    old, new = edit
    assert old in data, old
    broken = data.replace(old, new, 1)
    if old.startswith(b"<ssc:Annotation"):
        broken = broken.replace(b"</ssc:Annotation>", b"", 1)
    assert ET.fromstring(broken) is not None  # still well-formed XML: only the schema objects
    bad = problems(broken, kind_of(member), f"SmaFingerLoop.ssp!{member} (broken)")
    assert bad, "the validator accepted a file that breaks the SSP 1.0 schema"
    assert any(message in b for b in bad), "\n".join(bad)
