"""The win64 binaries, run: the project's own master `smafmu`, cross-built for Windows
(x86_64-pc-windows-gnu), runs Exp. b and the hand's cylindrical grip under Wine on the
win64 DLLs of dist/ (its importer takes binaries/win64/<id>.dll on Windows), and every
result equals the linux64 run's bit for bit. The FMUs compute their transcendental
functions with the pure-Rust `libm` crate (sma_physics::math), so no platform libm is in
the results. The per-column differences and both wall times go to
target/wine/COMPARISON.md.

Wine 8.0 (Debian 12) lacks bcryptprimitives.dll, whose ProcessPrng Rust's std imports;
tests/wine/bcryptprimitives.c is a stand-in that the test puts beside smafmu.exe (the
FMU DLLs, loaded by that process, use the same one). Windows 10 and later ship the real
one. Wine's prefix lives in target/wine/prefix; wineserver is stopped at the end."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import time

import pytest

from fmu import DIST, ROOT

WINE_DIR = ROOT / "target" / "wine"
BIN = WINE_DIR / "bin"
TARGET = "x86_64-pc-windows-gnu"
EXP_B = ROOT / "packaging" / "experiments" / "finger" / "exp_b.toml"
TIMES: dict[str, float] = {}
ROWS: list[str] = []


def wine_tool(name):
    for p in (f"/usr/lib/wine/{name}", shutil.which(name)):
        if p and os.path.exists(p):
            return p
    pytest.fail(f"{name} is missing: run bash packaging/setup-cross.sh --wine")


def cargo_target_dir():
    return os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))


@pytest.fixture(scope="module")
def wine():
    """A function that runs smafmu.exe under Wine with the given arguments."""
    wine64, wineserver = wine_tool("wine64"), wine_tool("wineserver")
    # both masters: the Linux one of `smafmu build` and the Windows one, cross-built once
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "packaging", "--bin", "smafmu"],
                   cwd=ROOT, check=True)
    subprocess.run(["cargo", "build", "--release", "-q", "--target", TARGET, "-p", "packaging",
                    "--bin", "smafmu"], cwd=ROOT, check=True)
    BIN.mkdir(parents=True, exist_ok=True)
    shutil.copy2(f"{cargo_target_dir()}/{TARGET}/release/smafmu.exe", BIN / "smafmu.exe")
    src = ROOT / "tests" / "wine"
    subprocess.run(["x86_64-w64-mingw32-gcc", "-O2", "-s", "-shared", "-nostdlib",
                    "-Wl,--entry,DllMain", "-Wl,--no-insert-timestamp",
                    "-o", str(BIN / "bcryptprimitives.dll"), str(src / "bcryptprimitives.c"),
                    str(src / "bcryptprimitives.def"), "-ladvapi32", "-lkernel32"], check=True)
    env = dict(os.environ, WINEPREFIX=str(WINE_DIR / "prefix"), WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=", RUST_BACKTRACE="0")
    env.pop("DISPLAY", None)
    if not (WINE_DIR / "prefix" / "system.reg").exists():
        subprocess.run([wine64, "wineboot", "--init"], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        subprocess.run([wineserver, "-w"], env=env, check=True)

    def run(*args):
        r = subprocess.run([wine64, str(BIN / "smafmu.exe"), *map(str, args)], cwd=ROOT, env=env,
                           capture_output=True, text=True)
        assert r.returncode == 0, f"smafmu.exe {' '.join(map(str, args))}:\n{r.stdout}\n{r.stderr}"
        return r.stdout

    yield run
    subprocess.run([wineserver, "-k"], env=env)
    write_comparison()


def linux(*args):
    exe = f"{cargo_target_dir()}/release/smafmu"
    r = subprocess.run([exe, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, f"smafmu {' '.join(map(str, args))}:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def timed(label, f, *args):
    t0 = time.perf_counter()
    f(*args)
    TIMES[label] = time.perf_counter() - t0


def compare(name, lin, win):
    """Whether two result CSVs are equal bit for bit (their text: `{:?}` round-trips every
    f64); records the max abs difference per column."""
    a = list(csv.reader(lin.open()))
    b = list(csv.reader(win.open()))
    assert a[0] == b[0], f"{name}: the columns differ"
    assert len(a) == len(b), f"{name}: {len(a) - 1} vs {len(b) - 1} samples"
    diffs = {}
    for j, col in enumerate(a[0]):
        diffs[col] = max(abs(float(x[j]) - float(y[j])) for x, y in zip(a[1:], b[1:]))
    differing = [f"{c}: {d:.3g}" for c, d in diffs.items() if d != 0]
    same_bits = lin.read_bytes() == win.read_bytes()
    ROWS.append(f"| {name} | {len(a) - 1} x {len(a[0]) - 1} | "
                f"{'yes' if same_bits else 'no'} | {', '.join(differing) or 'none'} |")
    return same_bits or f"{name}: win64 differs from linux64 (max abs diff per column: {differing})"


def write_comparison():
    if not ROWS:
        return
    lines = ["# win64 under Wine vs linux64 (tests/test_wine.py)", "",
             "| results | samples x columns | bit-identical | columns that differ (max abs diff) |",
             "|---|---|---|---|", *ROWS, "", "| run | linux64 | win64 under Wine |", "|---|---|---|"]
    for what in ("Exp. b", "SmaHand 15 s"):
        if f"linux {what}" in TIMES and f"wine {what}" in TIMES:
            lines.append(f"| {what} (wall, with process start) | {TIMES[f'linux {what}']:.2f} s | "
                         f"{TIMES[f'wine {what}']:.2f} s |")
    (WINE_DIR / "COMPARISON.md").write_text("\n".join(lines) + "\n")


def test_exp_b_on_win64_equals_linux64(wine):
    out = WINE_DIR / "runs"
    for side, f in (("linux", linux), ("wine", wine)):
        timed(f"{side} Exp. b", f, "run", EXP_B, "--dist", DIST, "--out", out / side / "exp_b",
              "--overwrite", "--no-plots")
    csvs = sorted(p.name for p in (out / "linux" / "exp_b").glob("*.csv"))
    assert len(csvs) == 2, csvs  # ANFTSMC and ESMC
    assert csvs == sorted(p.name for p in (out / "wine" / "exp_b").glob("*.csv"))
    results = [compare(n, out / "linux" / "exp_b" / n, out / "wine" / "exp_b" / n) for n in csvs]
    assert all(r is True for r in results), [r for r in results if r is not True]


def test_hand_grip_on_win64_equals_linux64(wine):
    out = WINE_DIR / "runs"
    for side, f in (("linux", linux), ("wine", wine)):
        (out / side).mkdir(parents=True, exist_ok=True)
        timed(f"{side} SmaHand 15 s", f, "simulate", DIST / "SmaHand.ssp", "--stop", "15",
              "--out", out / side / "SmaHand.csv")
    r = compare("SmaHand.csv", out / "linux" / "SmaHand.csv", out / "wine" / "SmaHand.csv")
    assert r is True, r


def test_foreign_fmu_gets_memory_and_finds_its_resources_under_wine(wine, tmp_path):
    """CallbackProbe (tests/foreign/probe), win64: it allocates through the master's
    callbacks and reads resources/value.txt through the resource URI, which on Windows
    must be file:///C:/... (RFC 8089), not file://C:\\..."""
    import sys
    sys.path.insert(0, str(ROOT / "tests" / "foreign"))
    import build_probe
    probe = build_probe.build(tmp_path, win64=True)
    out = tmp_path / "probe.csv"
    wine("simulate", probe, "--out", out)
    rows = list(csv.DictReader(out.open()))
    assert rows and {float(r["CallbackProbe.resource_value"]) for r in rows} == {float(build_probe.VALUE)}
