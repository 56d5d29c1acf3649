"""Disk detection in photographs, on synthetic photographs with known ground truth.

Beds from the engine (``tests/conftest.py``: a deposited monodisperse bed, a bidisperse one,
a clogged silo); lengths in d, image coordinates in px.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import ndimage as ndi

import granarch as ga
from granarch.cli.main import main
from granarch.experiments.image_series import arches_frame
from granarch.experiments.static_file import analyze_positions_file
from granarch.imaging import (
    ImageError,
    arch_agreement,
    arches_held,
    contact_tolerance,
    detect_disks,
    image_box,
    match_disks,
    positions_arches,
    render_bed,
)
from granarch.io.positions_csv import read_positions_csv


def _score(df, pos):
    det = df[["x", "y"]].to_numpy()
    di, ti = match_disks(det, pos, 0.25)
    err = np.hypot(*(det[di] - pos[ti]).T)
    return di, ti, float(np.sqrt(np.mean(err**2)))


@pytest.mark.parametrize("lighting", ["back", "front"])
def test_accuracy_at_30_px_per_d(mono_bed, lighting):
    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting=lighting, seed=3)
    df = detect_disks(rb.image, px_per_d=30)
    assert df.attrs["lighting"] == lighting  # "auto" found it
    di, ti, rms = _score(df, pos)
    assert len(di) >= 0.995 * len(pos)  # recall
    assert len(di) == len(df)  # no invented disk
    assert rms <= 0.01
    assert np.all(df["radius"] == 0.5)
    assert abs(df.attrs["width"] - box.width) < 0.01
    # the scale measured from the disks, within 0.5 %
    free = detect_disks(rb.image)
    assert abs(free.attrs["px_per_d"] / 30 - 1) < 0.005


@pytest.mark.parametrize("lighting", ["back", "front"])
def test_bidisperse_classes(bi_bed, lighting):
    """Small disks caged by touching neighbours show few edge points: they are fitted with
    their class's radius, and every disk is found with its class."""
    pos, rad, box = bi_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting=lighting, seed=5)
    df = detect_disks(rb.image)
    di, ti, rms = _score(df, pos)
    assert len(di) == len(pos) == len(df)
    assert abs(df.attrs["px_per_d"] / 30 - 1) < 0.005  # the scale measured from the disks
    given = detect_disks(rb.image, px_per_d=30)
    gi, _, grms = _score(given, pos)
    assert len(gi) == len(pos) == len(given)
    assert grms <= 0.01
    big = rad[ti] == 0.5
    assert np.all(df["radius_class"].to_numpy()[di] == np.where(big, 0, 1))
    assert np.allclose(df["radius"].to_numpy()[di][~big], 0.35, atol=0.01)
    nominal = detect_disks(rb.image, radius_classes=(0.5, 0.35))
    assert set(nominal["radius"]) == {0.5, 0.35}


@pytest.mark.parametrize("lighting", ["back", "front"])
def test_bidisperse_at_20_px_per_d(bi_bed, lighting):
    """At 20 px per d the small disks are 7 px in radius and caged: free circles fitted
    across two of them hold a pore and are refitted with their class's radius, and the
    disks the distance transform gives no seed are seeded from what the circles found leave
    of the mask. Every disk is found, in its class, none invented."""
    pos, rad, box = bi_bed
    rb = render_bed(pos, rad, box, px_per_d=20, lighting=lighting, seed=5)
    df = detect_disks(rb.image, px_per_d=20)
    di, ti, rms = _score(df, pos)
    assert len(di) == len(pos)  # every disk found
    assert len(df) == len(di)  # no invented disk
    assert rms <= 0.02  # [d], 0.4 px
    big = rad[ti] == 0.5
    assert np.all(df["radius_class"].to_numpy()[di] == np.where(big, 0, 1))
    # the scale measured from the disks: within the blur's own correction of a 10 px
    # radius, sigma^2 / 2r = 1.1 % (sigma 1.5 px), up to 1.03 % off here
    free = detect_disks(rb.image)
    assert abs(free.attrs["px_per_d"] / 20 - 1) < 0.02


def _detected_in_true_numbering(df, pos, rad):
    """Detected centres and radii renumbered as the truth (undetected disks keep theirs)."""
    det = df[["x", "y"]].to_numpy()
    di, ti = match_disks(det, pos, 0.25)
    P, R = pos.copy(), rad.copy()
    P[ti] = det[di]
    R[ti] = df["radius"].to_numpy()[di]
    return P, R


def test_arches_from_detected_positions(mono_bed):
    """``image_arches`` applies the tie tolerance (= the contact tolerance) by default."""
    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting="back", seed=3)
    res = ga.image_arches(rb.image, px_per_d=30, seed=0)
    assert res.contact_tol == res.tie_tol == contact_tolerance(res.disks.attrs["sigma_pos"])
    assert res.contact_tol == 0.02
    plain = ga.image_arches(rb.image, px_per_d=30, seed=0, tie_tol=0.0)
    assert plain.tie_tol == 0.0 and plain.summary()["tie_tol"] == 0.0
    P, R = res.disks[["x", "y"]].to_numpy(), res.disks["radius"].to_numpy()
    for tie, got in ((0.02, res), (0.0, plain)):
        *_, tab, _ = positions_arches(P, R, res.box, contact_tol=0.02, tie_tol=tie)
        assert list(map(list, tab["disks"])) == list(map(list, got.table["disks"]))


def _arches_found(bed, ppd, lighting, photo, criterion):
    """(true arches found, true arches) from one photograph of ``bed``: same criterion,
    seeds 0-4 of the random one, contact and tie tolerance 0.02 d, scale given."""
    pos, rad, box = bed
    rb = render_bed(pos, rad, box, px_per_d=ppd, lighting=lighting, seed=photo)
    d = detect_disks(rb.image, px_per_d=ppd)
    P, R = _detected_in_true_numbering(d, pos, rad)
    found = total = 0
    for seed in [0] if criterion == "lowest" else range(5):
        kw = {"criterion": criterion, "seed": seed, "contact_tol": 0.02, "tie_tol": 0.02}
        *_, tab_d, _ = positions_arches(P, R, image_box(d), **kw)
        *_, tab_t, _ = positions_arches(pos, rad, box, **kw)
        held = arches_held(tab_t["disks"], tab_d["disks"])
        found += int(held.sum())
        total += held.size
    return found, total


@pytest.mark.parametrize("criterion", ["random", "lowest"])
def test_arches_of_one_photograph_at_30_px_per_d(mono_bed, criterion):
    """One back-lit photograph of the monodisperse test bed at 30 px per d (noise seed 3):
    >= 98 % of its true arches found (same criterion, seed 0, contact and tie tolerance
    0.02 d)."""
    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting="back", seed=3)
    d = detect_disks(rb.image, px_per_d=30)
    P, R = _detected_in_true_numbering(d, pos, rad)
    kw = {"criterion": criterion, "contact_tol": 0.02, "tie_tol": 0.02}
    *_, tab_d, _ = positions_arches(P, R, image_box(d), **kw)
    *_, tab_t, _ = positions_arches(pos, rad, box, **kw)
    assert arch_agreement(tab_d["disks"], tab_t["disks"]) >= 0.98


@pytest.mark.parametrize("ppd", [30, 40])
@pytest.mark.parametrize("criterion", ["random", "lowest"])
def test_arches_from_detected_positions_target(mono_bed, bi_bed, silo_clog_bed, criterion,
                                               ppd):
    """The target, asserted: >= 98 % of the true arches found from detected positions at
    30 and 40 px per d (same criterion, same seeds), pooled over the three test beds
    (monodisperse, bidisperse, a silo's clog), back- and front-lit, two photographs of each
    (noise seeds 1 and 2): one photograph of a bed of 150 disks holds 16-36 arches, too few
    to measure 98 % on."""
    found = total = 0
    for bed in (mono_bed, bi_bed, silo_clog_bed):
        for lighting in ("back", "front"):
            for photo in (1, 2):
                f, t = _arches_found(bed, ppd, lighting, photo, criterion)
                found, total = found + f, total + t
    assert total > 200
    assert found / total >= 0.98


def test_arches_tie_bound(mono_bed):
    """Why the tie tolerance: the true positions with a Gaussian jitter of 0.0005 d (a
    sixth of the detection's error at 30 px per d, the contacts unchanged) lose more than
    2 % of the arches under the plain criterion, from the side and chord tests of disks in
    (near-)vertical stacks; with the tie tolerance they keep every arch (a pair can then
    change only if a margin of 0.02 d is crossed within 0.0005 d)."""
    pos, rad, box = mono_bed
    rng = np.random.default_rng(0)
    ags = {0.0: [], 0.02: []}
    for _ in range(4):
        Q = pos + rng.normal(0.0, 0.0005, pos.shape)
        for tie in ags:
            *_, tab_t, st_t = positions_arches(pos, rad, box, contact_tol=0.02, tie_tol=tie)
            *_, tab_q, st_q = positions_arches(Q, rad, box, contact_tol=0.02, tie_tol=tie)
            assert st_q["z_mean"] == st_t["z_mean"]  # the same contacts
            ags[tie].append(arch_agreement(tab_q["disks"], tab_t["disks"]))
    assert np.mean(ags[0.0]) < 0.98
    assert min(ags[0.02]) == 1.0


def test_cli_series_and_static_read_back(mono_bed, tmp_path):
    from skimage import io

    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=25, lighting="back", seed=1)
    io.imsave(tmp_path / "a.png", rb.image, check_contrast=False)
    (tmp_path / "bad.png").write_text("not an image")
    blank = np.full_like(rb.image, 200)
    io.imsave(tmp_path / "blank.png", blank, check_contrast=False)
    out = tmp_path / "out"
    args = ["-q", "image", str(tmp_path / "a.png"), str(tmp_path / "bad.png"),
            str(tmp_path / "blank.png"), "-o", str(out), "--lighting", "back"]
    assert main(args) == 2  # two bad photographs: reported, the good one processed
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["status"]) == ["ok", "failed", "failed"]
    assert "cannot be read" in summary["error"][1]
    assert "no disks" in summary["error"][2] or "uniform" in summary["error"][2]
    for suf in ("_positions.csv", "_arches.csv", "_overlay.png"):
        assert (out / f"a{suf}").stat().st_size > 0
    assert main(args) == 2  # the outputs exist: refused without --overwrite
    assert main(["-q", "image", str(tmp_path / "a.png"), "-o", str(out)]) == 2
    assert main(["-q", "image", str(tmp_path / "a.png"), "-o", str(out), "--overwrite"]) == 0
    # the positions file read back gives the same arches, with the photograph's tie
    # tolerance (= its contact tolerance); granarch static reads it with the plain one
    first = (out / "a_positions.csv").read_text().splitlines()[0]
    width = float(first.split("width = ")[1].split(" d")[0])
    tol = float(summary["contact_tol"][0])
    p, rr, bx = read_positions_csv(out / "a_positions.csv", width=width)
    *_, table, st = positions_arches(p, rr, bx, contact_tol=tol, tie_tol=tol)
    assert st["n_arches"] == int(summary["n_arches"][0])
    assert arches_frame(table).equals(pd.read_csv(out / "a_arches.csv", dtype={"disks": str}))
    assert float(summary["tie_tol"][0]) == tol
    r = analyze_positions_file(out / "a_positions.csv", width, tmp_path / "static",
                               contact_tol=tol)
    *_, plain, _ = positions_arches(p, rr, bx, contact_tol=tol)
    assert r["n_arches"] == len(plain["disks"])
    # granarch static with the photograph's tolerances finds the photograph's arches
    assert main(["-q", "static", str(out / "a_positions.csv"), "--width", str(width),
                 "--contact-tol", str(tol), "--tie-tol", str(tol), "-o",
                 str(tmp_path / "same")]) == 0
    same = pd.read_csv(tmp_path / "same" / "arches.csv", dtype={"disks": str})
    assert list(same["disks"]) == list(arches_frame(table)["disks"])
    assert main(["-q", "static", str(out / "a_positions.csv"), "--width", str(width),
                 "--tie-tol", "-1", "-o", str(tmp_path / "bad")]) == 2


def test_bad_input_named(mono_bed, tmp_path):
    """Every bad photograph's error names the file and what is wrong."""
    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting="back", seed=2)
    with pytest.raises(ImageError, match=r"missing\.png: file not found"):
        detect_disks(tmp_path / "missing.png")
    with pytest.raises(ImageError, match=r"^blank\.png: .*no disks"):
        detect_disks(np.full((200, 200), 0.7), lighting="back", path="blank.png")
    with pytest.raises(ImageError, match=r"^a\.png: wrong scale.*px_per_d = 45"):
        detect_disks(rb.image, px_per_d=45, path="a.png")
    with pytest.raises(ImageError, match=r"^a\.png: .*nominal radius 0\.7 d: wrong scale"):
        detect_disks(rb.image, px_per_d=30, radius_classes=(0.7,), path="a.png")
    for angle in (1.5, 8.0):
        tilted = ndi.rotate(rb.image, angle, reshape=True, cval=255, order=1)
        with pytest.raises(ImageError, match=r"^tilted\.png: (no cell found|the .* is "
                           r"tilted).*rotate"):
            detect_disks(tilted, lighting="back", path="tilted.png")


def test_batch_reports_each_bad_photograph(mono_bed, tmp_path):
    """In a series, each bad photograph (missing, tilted, no disks, unreadable) is reported
    with its reason, and the good ones are processed."""
    from skimage import io

    from granarch.experiments.image_series import analyze_images

    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=25, lighting="back", seed=1)
    io.imsave(tmp_path / "good1.png", rb.image, check_contrast=False)
    tilted = ndi.rotate(rb.image, 3.0, reshape=True, cval=255, order=1)
    io.imsave(tmp_path / "tilted.png", tilted, check_contrast=False)
    io.imsave(tmp_path / "blank.png", np.full((300, 200), 180, np.uint8), check_contrast=False)
    (tmp_path / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    io.imsave(tmp_path / "good2.png", rb.image, check_contrast=False)
    names = ["good1", "tilted", "missing", "blank", "broken", "good2"]
    summary, failed = analyze_images([tmp_path / f"{n}.png" for n in names], tmp_path / "o",
                                     lighting="back")
    assert list(summary["status"]) == ["ok", "failed", "failed", "failed", "failed", "ok"]
    assert [p for p, _ in failed] == [str(tmp_path / f"{n}.png")
                                      for n in ("tilted", "missing", "blank", "broken")]
    why = dict(failed)
    assert "no cell" in why[str(tmp_path / "tilted.png")] or \
        "tilted" in why[str(tmp_path / "tilted.png")]
    assert "file not found" in why[str(tmp_path / "missing.png")]
    assert "no disks" in why[str(tmp_path / "blank.png")]
    assert "cannot be read" in why[str(tmp_path / "broken.png")]
    assert summary["n_disks"][0] == summary["n_disks"][5] == len(pos)
    for n in ("good1", "good2"):
        assert (tmp_path / "o" / f"{n}_overlay.png").stat().st_size > 0
    assert not (tmp_path / "o" / "tilted_positions.csv").exists()


def test_bad_photographs(mono_bed, tmp_path):
    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=30, lighting="back", seed=2)
    bad = tmp_path / "x.png"
    bad.write_bytes(b"\x89PNG garbage")
    with pytest.raises(ImageError, match="x.png: cannot be read"):
        detect_disks(bad)
    with pytest.raises(ImageError, match="file not found"):
        detect_disks(tmp_path / "missing.png")
    with pytest.raises(ImageError, match="no disks|uniform"):
        detect_disks(np.full((200, 200), 0.7), lighting="back")
    with pytest.raises(ImageError, match="wrong scale"):
        detect_disks(rb.image, px_per_d=45)
    tilted = ndi.rotate(rb.image, 8.0, reshape=True, cval=255, order=1)
    with pytest.raises(ImageError, match="no cell|tilted"):
        detect_disks(tilted, lighting="back", path="tilted.png")
    assert issubclass(ImageError, ValueError)


def test_arguments_named():
    img = np.zeros((64, 64))
    with pytest.raises(ValueError, match="lighting"):
        detect_disks(img, lighting="side")
    with pytest.raises(ValueError, match="px_per_d"):
        detect_disks(img, px_per_d=-3)
    with pytest.raises(ValueError, match="radius_classes"):
        detect_disks(img, radius_classes="many")
    with pytest.raises(ValueError, match="box"):
        detect_disks(img, box=(10, 5, 30), lighting="back")
    with pytest.raises(ValueError, match="sigma_pos"):
        contact_tolerance(-1.0)
    with pytest.raises(ValueError, match="criterion"):
        ga.image_arches(img, criterion="best")
    with pytest.raises(ValueError, match="tie_tol"):
        ga.image_arches(img, tie_tol=-0.01)
    with pytest.raises(ValueError, match="snr"):
        render_bed([[1.0, 0.5]], 0.5, ga.Box(width=3.0), snr=0)


def test_series_on_dask_writes_the_same_files(mono_bed, tmp_path):
    """``granarch image --workers 2`` (a Dask LocalCluster) writes what the serial run
    writes, the bad photograph reported the same way."""
    from skimage import io

    pos, rad, box = mono_bed
    photos = []
    for k in (1, 2):
        rb = render_bed(pos, rad, box, px_per_d=25, lighting="back", seed=k)
        io.imsave(tmp_path / f"p{k}.png", rb.image, check_contrast=False)
        photos.append(str(tmp_path / f"p{k}.png"))
    (tmp_path / "bad.png").write_text("not an image")
    photos.append(str(tmp_path / "bad.png"))
    assert main(["-q", "image", *photos, "-o", str(tmp_path / "serial")]) == 2
    assert main(["-q", "image", *photos, "-o", str(tmp_path / "dask"), "--workers", "2"]) == 2
    for name in ("summary.csv", "p1_positions.csv", "p2_positions.csv", "p1_arches.csv",
                 "p2_arches.csv"):
        assert (tmp_path / "dask" / name).read_bytes() == \
            (tmp_path / "serial" / name).read_bytes(), name
    assert main(["-q", "image", photos[0], "-o", str(tmp_path / "w0"), "--workers", "0"]) == 2


def test_arches_compared_as_sets_of_disks():
    """Worked by hand: an arch is the same when its disks are, in any order."""
    a = [[3, 1, 2], [7, 8]]
    b = [[1, 2, 3], [7, 9], [4, 5]]
    assert arches_held(a, b).tolist() == [True, False]
    assert arches_held(b, a).tolist() == [True, False, False]
    assert arch_agreement(a, b) == pytest.approx(1 / 3)
    assert arch_agreement(b, a) == 0.5
    assert arch_agreement([], []) == 1.0 and arch_agreement(a, []) == 0.0
