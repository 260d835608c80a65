"""Every document the project cites is in the repository: no file names the
specification that lives outside it, every relative link and every docs/ path resolves,
and every section of the model reference that code or docs cite exists."""

import re
import subprocess
import zipfile

import pytest

from fmu import ALL_FMUS, ROOT

# the name of the specification this project was written from, which users do not have
# (spelled in two halves so that this file does not name it)
OUTSIDE = "MODEL" + "_SPEC"


def tracked():
    """Every tracked text file (any file without a NUL byte: data tables, C sources, XML and
    system files too, not a list of suffixes that a new kind of file slips past)."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    files = [ROOT / f for f in out.split("\0") if f and (ROOT / f).is_file()]
    return [p for p in files if b"\0" not in p.read_bytes()]


def sections():
    text = (ROOT / "docs" / "model-reference.md").read_text()
    return set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.?\s", text, re.M))


def test_no_file_cites_the_outside_specification():
    bad = [str(p.relative_to(ROOT)) for p in tracked() if OUTSIDE in p.read_text(errors="replace")]
    assert not bad, f"these files cite a document users do not have: {bad}"


def test_docs_paths_and_links_resolve():
    missing = []
    for p in tracked():
        text = p.read_text(errors="replace")
        for m in re.findall(r"\bdocs/[\w.-]+\.md\b", text):
            if not (ROOT / m).exists():
                missing.append((str(p.relative_to(ROOT)), m))
        if p.suffix == ".md":
            for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
                if re.match(r"^[a-z]+://", target) or target.startswith(("results/", "dist/")):
                    continue
                if not (p.parent / target).exists():
                    missing.append((str(p.relative_to(ROOT)), target))
    assert not missing, missing


def test_cited_sections_of_the_model_reference_exist():
    have = sections()
    assert {"1", "1.10", "2", "2.8", "5", "6", "8", "9", "10"} <= have
    wrong = []
    for p in tracked():
        for sec in re.findall(r"model-reference\.md §(\d+(?:\.\d+)?)", p.read_text(errors="replace")):
            if sec not in have:
                wrong.append((str(p.relative_to(ROOT)), sec))
    assert not wrong, wrong


@pytest.mark.parametrize("path", ALL_FMUS, ids=[p.stem for p in ALL_FMUS])
def test_the_shipped_fmus_cite_nothing_missing(path):
    z = zipfile.ZipFile(path)
    for name in ("modelDescription.xml", "documentation/index.html"):
        assert OUTSIDE not in z.read(name).decode(), name


@pytest.mark.parametrize("path", ALL_FMUS, ids=[p.stem for p in ALL_FMUS])
def test_the_fmu_documentation_is_the_reference_with_an_example(path):
    z = zipfile.ZipFile(path)
    html = z.read("documentation/index.html").decode()
    model = path.stem
    # its sections of the model reference, the same text as docs/model-reference.md
    reference = (ROOT / "docs" / "model-reference.md").read_text()
    assert '<h2 id="0-conventions">' in html and '<h2 id="6-timing-rules-all-fmus">' in html
    assert "Provenance tags" in html and "Provenance tags" in reference
    assert "validity rules" in html.lower()
    # the example: the experiment file, verbatim, and its figure inside documentation/
    example = (ROOT / "packaging" / "experiments" / "examples" / f"{model}.toml").read_text()
    first_comment = example.splitlines()[0].replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    assert first_comment in html
    png = z.read("documentation/response.png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert '<img src="response.png"' in html
    # temperatures are shown in degC beside their kelvin
    if "<code>Ta</code>" in html.split('id="variables"')[1]:
        assert "297.15 (24 degC)" in html
    # links only to anchors on the page or to the web: the FMU carries no other file
    ids = set(re.findall(r'id="([^"]+)"', html))
    for href in re.findall(r'href="([^"]+)"', html):
        assert href.startswith(("http://", "https://")) or href[1:] in ids, href


def test_every_fmu_has_an_example_file():
    examples = {p.stem for p in (ROOT / "packaging" / "experiments" / "examples").glob("*.toml")}
    assert {p.stem for p in ALL_FMUS} <= examples


def fmpy_snippet(example):
    """The FMPy code in an example file's comments ("The same in FMPy:"), or None."""
    lines = example.read_text().splitlines()
    if "# The same in FMPy:" not in lines:
        return None
    code = []
    for line in lines[lines.index("# The same in FMPy:") + 1:]:
        if not line.startswith("#   "):
            break
        code.append(line[4:])
    return "\n".join(code)


SNIPPETS = [p for p in sorted((ROOT / "packaging" / "experiments" / "examples").glob("*.toml")) if fmpy_snippet(p)]


def test_the_fmpy_code_of_the_examples_is_found():
    assert {p.stem for p in SNIPPETS} >= {"SmaFingerPlant", "SmaWireActuator"}


@pytest.mark.parametrize("example", SNIPPETS, ids=[p.stem for p in SNIPPETS])
def test_the_fmpy_code_of_an_example_gives_its_response(example, tmp_path, monkeypatch):
    """What an FMU page says FMPy does is what `smafmu run` on the example computes."""
    import csv

    import numpy as np

    from fmu import DIST

    out = tmp_path / "out"
    r = subprocess.run([str(ROOT / "target" / "release" / "smafmu"), "run", str(example), "--dist", str(DIST),
                        "--out", str(out), "--no-plots"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    (csv_file,) = out.glob("*.csv")
    with open(csv_file) as f:
        rows = list(csv.DictReader(f))
    monkeypatch.chdir(DIST)
    ns = {}
    exec(fmpy_snippet(example), ns)
    res = ns["r"]
    assert len(res) == len(rows)
    names = [n for n in res.dtype.names if n != "time"]
    assert len(names) >= 3
    for name in names:
        ours = np.array([float(row[f"{example.stem}.{name}"]) for row in rows])
        worst = np.max(np.abs(res[name] - ours))
        assert worst <= 1e-9 * max(1.0, np.max(np.abs(ours))), (name, worst)
