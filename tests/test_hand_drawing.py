"""The hand drawn (docs/model-reference.md §5.1) through the command line and experiment files:
`smafmu simulate ... --draw` animates or draws a hand run and refuses a system that is not a hand,
naming what it lacks; an experiment file's `draw` likewise."""

import subprocess

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"


def smafmu(*args, cwd=None):
    return subprocess.run([str(SMAFMU), *map(str, args)], capture_output=True, text=True, cwd=cwd)


def gif_frames(data: bytes) -> int:
    """The number of images in a GIF (its image descriptors), read block by block."""
    assert data[:6] in (b"GIF87a", b"GIF89a")
    flags = data[10]
    i = 13 + (3 * 2 ** ((flags & 7) + 1) if flags & 0x80 else 0)
    frames = 0

    def skip_sub_blocks(i):
        while data[i]:
            i += data[i] + 1
        return i + 1

    while data[i] != 0x3B:
        if data[i] == 0x21:  # extension: label, then sub-blocks
            i = skip_sub_blocks(i + 2)
        elif data[i] == 0x2C:  # image: descriptor, local palette, LZW size, sub-blocks
            frames += 1
            f = data[i + 9]
            i += 10 + (3 * 2 ** ((f & 7) + 1) if f & 0x80 else 0)
            i = skip_sub_blocks(i + 1)
        else:
            raise AssertionError(f"not a GIF block at byte {i}: {data[i]:#x}")
    return frames


def test_a_hand_run_is_animated_at_ten_frames_a_simulated_second(tmp_path):
    gif = tmp_path / "grasp.gif"
    r = smafmu("simulate", DIST / "SmaHand.ssp", "--stop", "3", "--set", "command.posture=3",
               "--set", "object.object=1", "--out", tmp_path / "grasp.csv", "--draw", gif)
    assert r.returncode == 0, r.stderr
    data = gif.read_bytes()
    assert abs(gif_frames(data) - 30) <= 1 and len(data) < 5_000_000
    assert "drew grasp.gif (31 frames" in r.stdout, r.stdout
    # the CSV still holds every output, and what the drawing read
    header = (tmp_path / "grasp.csv").read_text().splitlines()[0].split(",")
    assert {"plant_index.theta", "object.held", "object.object1_radius"} <= set(header)


def test_a_hand_run_is_drawn_as_a_png(tmp_path):
    png = tmp_path / "hand.png"
    r = smafmu("simulate", DIST / "SmaHand.ssp", "--stop", "1", "--set", "command.posture=1",
               "--record", "plant_index.theta", "--out", tmp_path / "x.csv", "--draw", png)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_draw_on_a_system_that_is_not_a_hand_is_refused_naming_what_it_lacks(tmp_path):
    r = smafmu("simulate", DIST / "SmaFingerLoop.ssp", "--stop", "0.1", "--out", tmp_path / "x.csv",
               "--draw", tmp_path / "x.gif")
    assert r.returncode != 0, r.stdout
    assert "--draw" in r.stderr and "needs a hand system" in r.stderr, r.stderr
    for lacking in ["plant_thumb (SmaFingerPlant)", "plant_little", "command (HandCommand)", "object (GraspObject)"]:
        assert lacking in r.stderr, r.stderr
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.gif").exists()


def test_draw_to_a_file_that_is_neither_gif_nor_png_is_refused(tmp_path):
    r = smafmu("simulate", DIST / "SmaHand.ssp", "--stop", "0.1", "--out", tmp_path / "x.csv",
               "--draw", tmp_path / "x.mp4")
    assert r.returncode != 0 and "name a .gif" in r.stderr, r.stderr
    assert not (tmp_path / "x.csv").exists()


def test_an_experiment_file_asks_for_the_drawings(tmp_path):
    exp = tmp_path / "mine.toml"
    exp.write_text(
        'title = "my grasp"\nsystem = "SmaHand.ssp"\nduration = "2 s"\ndraw = ["figure", "animation"]\n'
        '[start]\n"command.posture" = 4\n"object.object" = 2\n')
    out = tmp_path / "out"
    r = smafmu("run", exp, "--dist", DIST, "--out", out)
    assert r.returncode == 0, r.stderr
    assert gif_frames((out / "mine.gif").read_bytes()) == 21
    assert (out / "mine_hand.png").exists()
    report = (out / "REPORT.md").read_text()
    assert "![mine, animated](mine.gif)" in report and "![mine_hand](mine_hand.png)" in report
    assert "`mine.gif` (21 frames" in report


def test_an_experiment_file_s_draw_is_checked(tmp_path):
    exp = tmp_path / "finger.toml"
    exp.write_text('title = "t"\nsystem = "SmaFingerLoop.ssp"\nduration = "1 s"\ndraw = ["animation"]\n')
    r = smafmu("run", exp, "--dist", DIST, "--out", tmp_path / "o")
    assert r.returncode != 0 and "field draw" in r.stderr and "plant_thumb" in r.stderr, r.stderr
    exp.write_text('title = "t"\nsystem = "SmaHand.ssp"\nduration = "1 s"\ndraw = ["video"]\n')
    r = smafmu("run", exp, "--dist", DIST, "--out", tmp_path / "o")
    assert r.returncode != 0 and '"video": use "figure" and/or "animation"' in r.stderr, r.stderr
