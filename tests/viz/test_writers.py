"""GIF / MP4 / PNG writers: streamed, readable, the right frames, and atomic."""

from __future__ import annotations

import os
from pathlib import Path

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

from robosim.viz import gif, writers
from robosim.viz.colours import gif_palette
from robosim.viz.gif import GifWriter
from robosim.viz.writers import Mp4Writer, PngWriter, Recording

W, H = 64, 48


def frame(k: int, w: int = W, h: int = H) -> np.ndarray:
    """Frame k: palette colours, a square moving one column per frame and a varying bar."""
    pal = gif_palette()
    f = np.empty((h, w, 3), np.uint8)
    f[:] = pal[0]
    f[10:20, k % (w - 10): k % (w - 10) + 10] = pal[4]
    f[h - 4:, : (3 * k) % w + 1] = pal[20 + k % 30]
    return f


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


def gif_durations_ms(path: Path) -> list[int]:
    with Image.open(path) as im:
        out = []
        for i in range(im.n_frames):
            im.seek(i)
            out.append(im.info["duration"])
        return out


# --- GIF ----------------------------------------------------------------------------------------


def test_gif_has_the_frames_size_and_exact_palette_colours(tmp_path):
    n = 12
    frames = [frame(k) for k in range(n)]
    path = tmp_path / "a.gif"
    with GifWriter(path, fps=10) as g:
        for f in frames:
            g.append(f)
        assert not path.exists()  # only the temporary file so far
        assert len(leftovers(tmp_path)) == 1 and leftovers(tmp_path)[0].endswith(".gif")
    assert path.exists() and leftovers(tmp_path) == []
    props = iio.improps(path, index=None)
    assert props.shape == (n, H, W, 3)
    back = iio.imread(path, index=None)[..., :3]
    np.testing.assert_array_equal(back, np.stack(frames))  # palette colours map exactly
    assert gif_durations_ms(path) == [100] * n


def test_gif_delays_keep_the_total_time_and_identical_frames_merge(tmp_path):
    path = tmp_path / "b.gif"
    with GifWriter(path, fps=30) as g:
        for k in range(30):
            g.append(frame(k))
    d = gif_durations_ms(path)
    assert len(d) == 30 and sum(d) == 1000 and set(d) <= {30, 40}
    path2 = tmp_path / "c.gif"
    with GifWriter(path2, fps=10) as g:
        for k in (0, 0, 0, 1, 2, 2):
            g.append(frame(k))
        assert g.frames_in == 6 and g.frames_out == 2  # third still pending
    assert gif_durations_ms(path2) == [300, 100, 200]
    np.testing.assert_array_equal(iio.imread(path2, index=2)[..., :3], frame(2))


def test_gif_maps_other_colours_to_near_ones(tmp_path):
    rng = np.random.default_rng(1)
    f = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    path = tmp_path / "n.gif"
    with GifWriter(path) as g:
        g.append(f)
        g.append(f[::-1].copy())
    back = iio.imread(path, index=None)[..., :3].astype(int)
    assert back.shape == (2, H, W, 3)
    assert np.abs(back[0] - f).mean() < 40
    assert np.abs(back[1] - f[::-1]).mean() < 40


def test_renderer_palette_colours_are_in_distinct_bins():
    """Every palette colour gets its own table entry, so the GIF shows them exactly."""
    pal = gif_palette()
    assert len(np.unique(gif._bin_of(pal))) == len(pal)


def test_gif_rejects_bad_frames_and_empty_output(tmp_path):
    path = tmp_path / "d.gif"
    g = GifWriter(path)
    with pytest.raises(ValueError):
        g.append(np.zeros((H, W), np.uint8))
    g.append(frame(0))
    with pytest.raises(ValueError):
        g.append(frame(1, w=W + 2))
    g.abort()
    assert not path.exists() and leftovers(tmp_path) == []
    with pytest.raises(ValueError), GifWriter(path):
        pass  # no frames: nothing written
    assert not path.exists() and leftovers(tmp_path) == []
    with pytest.raises(ValueError):
        GifWriter(path, palette=np.zeros((256, 3), np.uint8))
    with pytest.raises(ValueError):
        GifWriter(path, fps=0)


# --- MP4 and PNG --------------------------------------------------------------------------------


def test_mp4_has_the_frames_and_size_odd_sizes_padded(tmp_path):
    n = 9
    path = tmp_path / "a.mp4"
    with Mp4Writer(path, fps=10) as m:
        for k in range(n):
            m.append(frame(k, w=W - 1, h=H - 1))
        assert not path.exists()
    assert leftovers(tmp_path) == []
    with iio2.get_reader(path, format="FFMPEG") as r:
        assert r.count_frames() == n
        assert tuple(r.get_meta_data()["size"]) == (W, H)  # padded to even
        assert r.get_meta_data()["fps"] == pytest.approx(10.0)
        first = r.get_data(0)
    assert first.shape == (H, W, 3)
    assert np.abs(first[: H - 1, : W - 1].astype(int) - frame(0, W - 1, H - 1)).mean() < 12


def _fake_ffmpeg(tmp_path: Path, body: str) -> str:
    """A stand-in for ffmpeg: a shell script reading the frames, then running ``body`` with
    ``$out`` the output path (the last argument)."""
    exe = tmp_path / "fake-ffmpeg"
    exe.write_text('#!/bin/sh\nfor out in "$@"; do :; done\ncat > /dev/null\n' + body + "\n")
    exe.chmod(0o755)
    return str(exe)


@pytest.mark.parametrize("body, needle", [
    ('echo "Conversion failed: something broke" >&2; exit 1',
     "ffmpeg ended with status 1 (Conversion failed: something broke)"),
    ('echo "[out] Error: No space left on device" >&2; exit 1', "No space left on device"),
    ('printf "not an mp4" > "$out"; exit 0', "ffmpeg wrote no complete MP4"),
    ('head -c 1500 "$REAL" > "$out"; exit 0', "runs past the end of the file"),  # cut short
])
def test_mp4_kept_only_when_ffmpeg_succeeded_and_the_file_is_whole(tmp_path, monkeypatch,
                                                                  body, needle):
    real = tmp_path / "real.mp4"
    with Mp4Writer(real, fps=10) as m:
        for k in range(20):
            m.append(frame(k))
    assert writers.check_mp4_container(real) is None and real.stat().st_size > 1500
    monkeypatch.setenv("REAL", str(real))
    out = tmp_path / "out"
    out.mkdir()
    old = out / "a.mp4"
    old.write_bytes(b"the earlier good MP4")
    monkeypatch.setattr(writers, "ffmpeg_exe", lambda: _fake_ffmpeg(tmp_path, body))
    m = Mp4Writer(old, fps=10)
    for k in range(3):
        m.append(frame(k))
    with pytest.raises(OSError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        m.close()
    assert old.read_bytes() == b"the earlier good MP4"
    assert sorted(p.name for p in out.iterdir()) == ["a.mp4"]


def test_png_is_the_frame(tmp_path):
    path = tmp_path / "a.png"
    with PngWriter(path) as p:
        p.write(frame(3))
    np.testing.assert_array_equal(iio.imread(path), frame(3))


# --- Recording ----------------------------------------------------------------------------------


def test_recording_writes_all_three(tmp_path):
    gif, mp4, png = tmp_path / "r.gif", tmp_path / "r.mp4", tmp_path / "r.png"
    n = 10
    with Recording(gif=gif, mp4=mp4, png=png, fps=10, progress=False) as rec:
        for k in range(n):
            assert rec.offer(k, lambda k=k: frame(k))
        rec.final(frame(n, w=W, h=H))
    assert rec.frames == n + 1 and rec.renders == n
    assert iio.improps(gif, index=None).shape == (n + 1, H, W, 3)
    with iio2.get_reader(mp4, format="FFMPEG") as r:
        assert r.count_frames() == n + 1
    assert iio.imread(png).shape == (H, W, 3)
    np.testing.assert_array_equal(iio.imread(png), frame(n))
    assert leftovers(tmp_path) == []


def test_every_decimates_and_skipped_frames_are_never_drawn(tmp_path):
    calls = []

    def render(k: int):
        calls.append(k)
        return frame(k)

    gif = tmp_path / "e.gif"
    with Recording(gif=gif, every=5, progress=False) as rec:
        for k in range(23):
            rec.offer(k, lambda k=k: render(k))
        rec.final(frame(23))
    assert calls == [0, 5, 10, 15, 20]
    assert iio.improps(gif, index=None).shape[0] == 6
    np.testing.assert_array_equal(iio.imread(gif, index=5)[..., :3], frame(23))


def test_nothing_is_drawn_when_nothing_is_recorded(tmp_path):
    def boom():
        raise AssertionError("render called")

    with Recording(progress=False) as rec:
        assert not rec.active
        for k in range(5):
            assert not rec.offer(k, boom)
        rec.final(frame(0))
    png = tmp_path / "only.png"
    with Recording(png=png, progress=False) as rec:
        assert not rec.offer(0, boom)  # no video: no frames drawn
        rec.final(frame(1))
    np.testing.assert_array_equal(iio.imread(png), frame(1))


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupt_leaves_no_file_and_existing_targets_untouched(tmp_path, exc):
    gif, mp4, png = tmp_path / "x.gif", tmp_path / "x.mp4", tmp_path / "x.png"
    gif.write_bytes(b"old gif")
    os.utime(gif, (1_000_000, 1_000_000))

    def frames():
        for k in range(20):
            if k == 7:
                raise exc("stop")
            yield frame(k)

    with pytest.raises(exc), Recording(gif=gif, mp4=mp4, png=png, progress=False) as rec:
        for k, f in enumerate(frames()):
            rec.offer(k, lambda f=f: f)
            assert len(leftovers(tmp_path)) == 3  # the three temporary files, beside
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.gif"]
    assert gif.read_bytes() == b"old gif" and gif.stat().st_mtime == 1_000_000


def test_failing_output_aborts_the_others(tmp_path):
    gif = tmp_path / "ok.gif"
    png = tmp_path / "sub" / "missing-dir.png"  # its folder does not exist
    with pytest.raises(FileNotFoundError), Recording(gif=gif, png=png, progress=False):
        pass
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError), Recording(gif=gif, progress=False):
        pass  # no frames at all
    assert list(tmp_path.iterdir()) == []


def test_a_successful_recording_replaces_an_old_file(tmp_path):
    gif = tmp_path / "old.gif"
    gif.write_bytes(b"old")
    with Recording(gif=gif, progress=False) as rec:
        rec.offer(0, lambda: frame(0))
        rec.final(frame(1))
    assert iio.improps(gif, index=None).shape == (2, H, W, 3)
    assert leftovers(tmp_path) == []


def test_recording_api_misuse(tmp_path):
    rec = Recording(gif=tmp_path / "m.gif", progress=False)
    with pytest.raises(RuntimeError):
        rec.offer(0, lambda: frame(0))
    with pytest.raises(ValueError):
        Recording(every=0)
    with rec:
        rec.final(frame(0))
        with pytest.raises(RuntimeError):
            rec.final(frame(1))


def test_progress_bar_only_on_a_terminal(tmp_path, monkeypatch, capsys):
    class Tty:
        def __init__(self, tty: bool) -> None:
            self.tty = tty

        def isatty(self) -> bool:
            return self.tty

        def write(self, s: str) -> int:
            return len(s)

        def flush(self) -> None:
            pass

    monkeypatch.setattr(writers.sys, "stderr", Tty(False))
    assert not writers._progress_wanted(True, 1000, 10)
    assert not writers._progress_wanted(None, 1000, 10)
    monkeypatch.setattr(writers.sys, "stderr", Tty(True))
    assert writers._progress_wanted(True, 5, 10)
    assert not writers._progress_wanted(False, 1000, 10)
    assert writers._progress_wanted(None, 31, 10)
    assert not writers._progress_wanted(None, 30, 10)
    assert not writers._progress_wanted(None, None, 10)
    # On a terminal a long recording shows a bar.
    written: list[str] = []
    tty = Tty(True)
    tty.write = lambda s: written.append(s) or len(s)  # type: ignore[method-assign]
    monkeypatch.setattr(writers.sys, "stderr", tty)
    with Recording(gif=tmp_path / "bar.gif", fps=10, progress_total=40) as rec:
        for k in range(40):
            rec.offer(k, lambda k=k: frame(k))
        rec.final(frame(40))
    assert any("frame" in s for s in written)
    monkeypatch.undo()
    # Under pytest stderr is not a terminal: nothing is printed, even when asked.
    with Recording(gif=tmp_path / "p.gif", progress=True, progress_total=100) as rec:
        for k in range(3):
            rec.offer(k, lambda k=k: frame(k))
        rec.final(frame(3))
    got = capsys.readouterr()
    assert got.out == "" and got.err == ""


def test_gif_writer_streams(tmp_path):
    """The GIF grows on disk while frames come: nothing but the previous frame is kept."""
    path = tmp_path / "s.gif"
    with GifWriter(path) as g:
        sizes = []
        for k in range(40):
            g.append(frame(k, w=320, h=240))
            g._fp.flush()
            sizes.append(g.tmp_path.stat().st_size)
        assert sizes[-1] > sizes[10] > sizes[1] > 0
        assert not hasattr(g, "_frames")
