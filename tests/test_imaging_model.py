"""The model fit of a photograph (``granarch.imaging.refine``) on hand-built scenes whose
answer is known exactly, and photographs of a silo (an outlet in the base).

The scenes are drawn by :func:`granarch.imaging.render_bed`: disks antialiased by a linear
ramp of 1 px across each edge (a variance of 1/12 px^2), then a Gaussian point-spread
function of ``blur_px``; the edge the model sees is blurred by ``sqrt(blur_px^2 + 1/12)``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import granarch as ga
from granarch.cli.main import main
from granarch.imaging import arches_held, detect_disks, image_arches, match_disks, render_bed
from granarch.imaging.refine import fit_blur, refine_disks
from granarch.io.positions_csv import PositionsFileError, read_positions_csv

PX = 30.0  # [px per d]
# two disks on the base touching each other, one resting on both, one on the left wall, one
# alone: every kind of neighbour an edge can have
SCENE = np.array([[1.0, 0.5], [2.0, 0.5], [1.5, 0.5 + math.sqrt(3) / 2], [0.5, 2.3],
                  [4.2, 3.1]])
BOX = ga.Box(width=6.0)


def _errors(d, rb):
    """Detected minus true centres [px], in the scene's order; all disks found."""
    true = rb.disks[["x_px", "y_px"]].to_numpy()
    di, ti = match_disks(d[["x_px", "y_px"]].to_numpy(), true, 5.0)
    assert len(di) == len(true) == len(d)
    err = np.empty_like(true)
    err[ti] = d[["x_px", "y_px"]].to_numpy()[di] - true[ti]
    sig = np.empty(len(true))
    sig[ti] = d["sigma"].to_numpy()[di] * PX
    return err, sig


@pytest.mark.parametrize("blur", [0.7, 1.5])
def test_the_blur_is_measured(blur):
    rb = render_bed(SCENE, 0.5, BOX, px_per_d=PX, blur_px=blur, snr=math.inf)
    d = detect_disks(rb.image, px_per_d=PX)
    assert d.attrs["blur_px"] == pytest.approx(math.sqrt(blur**2 + 1 / 12), rel=0.03)


def test_a_blurred_photograph():
    """A blur of 4.5 px (the cell given: its edges are too soft to find) keeps every disk
    and their centres within 0.01 d (0.4 px), the detection's target: the fit's bands widen
    with the blur."""
    rb = render_bed(SCENE, 0.5, BOX, px_per_d=40, blur_px=4.5, snr=math.inf)
    d = detect_disks(rb.image, px_per_d=40, box=rb.box_px)
    true = rb.disks[["x_px", "y_px"]].to_numpy()
    di, ti = match_disks(d[["x_px", "y_px"]].to_numpy(), true, 5.0)
    assert len(di) == len(SCENE) == len(d)
    assert np.abs(d[["x_px", "y_px"]].to_numpy()[di] - true[ti]).max() < 0.4
    assert d.attrs["blur_px"] > 3.5


def test_centres_and_cell_without_noise():
    """Without noise the fit is exact to a hundredth of a pixel (0.0003 d), for the disks
    that touch each other, the base and the wall too; so is the cell."""
    rb = render_bed(SCENE, 0.5, BOX, px_per_d=PX, snr=math.inf)
    d = detect_disks(rb.image, px_per_d=PX)
    err, _ = _errors(d, rb)
    assert np.abs(err).max() < 0.01
    assert np.allclose(d.attrs["box_px"], rb.box_px, atol=0.01)
    # the contacts: the gaps of the three touching pairs within 0.0005 d of 0
    xy = d[["x", "y"]].to_numpy()[match_disks(d[["x", "y"]].to_numpy(), SCENE)[0]]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert abs(np.hypot(*(xy[i] - xy[j])) - 1.0) < 5e-4


def test_the_standard_error_is_the_scatter():
    """The error each centre is given (``sigma``, from the fit's normal matrix and
    residuals) is the scatter of the centre over photographs that differ only in their
    noise (SNR 10), and the centres are unbiased."""
    n = 24
    est, sig = [], []
    for seed in range(n):
        rb = render_bed(SCENE, 0.5, BOX, px_per_d=PX, snr=10.0, seed=seed)
        err, s = _errors(detect_disks(rb.image, px_per_d=PX), rb)
        est.append(err)
        sig.append(s)
    est, sig = np.array(est), np.array(sig)  # (photos, disks, 2), (photos, disks)
    scatter = est.std(axis=0, ddof=1)  # [px] per disk and coordinate
    ratio = np.sqrt(np.mean(scatter**2)) / np.sqrt(np.mean(sig**2))
    # 5 disks x 2 coordinates x 23 degrees of freedom: the ratio is known to about 5 %
    assert 0.8 < ratio < 1.25
    bias = np.abs(est.mean(axis=0))
    assert np.all(bias < 4 * scatter / math.sqrt(n))


def test_arguments_named():
    c = np.zeros((64, 64))
    with pytest.raises(ValueError, match="one shape"):
        refine_disks(c, [1.0, 2.0], [1.0], [5.0, 5.0], (2, 60, 60), sigma=1.0)
    with pytest.raises(ValueError, match="box_px"):
        fit_blur(c, [30.0], [30.0], [5.0], (2, 60))
    with pytest.raises(ValueError, match="fit_r"):
        refine_disks(c, [30.0], [30.0], [5.0], (2, 60, 60), sigma=1.0, fit_r=[True, False])
    with pytest.raises(ValueError, match="sweeps"):
        refine_disks(c, [30.0], [30.0], [5.0], (2, 60, 60), sigma=1.0, sweeps=0)
    with pytest.raises(ValueError, match="below the base"):
        render_bed([[1.0, -0.2]], 0.5, BOX)


@pytest.mark.parametrize("lighting", ["back", "front"])
def test_a_silo_photograph(silo_clog_bed, lighting):
    """A clogged silo: every disk and the outlet found, and the box of the arches has it."""
    pos, rad, box = silo_clog_bed
    rb = render_bed(pos, rad, box, px_per_d=PX, lighting=lighting, seed=1)
    assert rb.outlet_px is not None
    d = detect_disks(rb.image, px_per_d=PX)
    di, ti = match_disks(d[["x", "y"]].to_numpy(), pos, 0.25)
    assert len(di) == len(pos) == len(d)
    width, x_mid = d.attrs["outlet"]
    assert width == pytest.approx(box.outlet_width, abs=0.01)
    assert x_mid == pytest.approx(0.5 * box.width, abs=0.01)
    assert np.allclose(d.attrs["outlet_px"], rb.outlet_px, atol=0.3)
    res = image_arches(rb.image, px_per_d=PX)
    assert res.box.has_outlet and res.summary()["outlet_width"] == pytest.approx(width)
    # the clog: the chain that closes the outlet is the simulation's
    truth = ga.blocking_arch(pos, rad, box)
    assert truth.size >= 2
    m = dict(zip(*match_disks(res.disks[["x", "y"]].to_numpy(), pos, 0.25), strict=True))
    assert [m[i] for i in res.blocking_arch()] == truth.tolist()
    assert res.summary()["blocking_arch_size"] == truth.size
    # given instead of detected, the same cell
    given = detect_disks(rb.image, px_per_d=PX, box=(*rb.box_px, *rb.outlet_px))
    assert given.attrs["outlet"] == pytest.approx(
        (box.outlet_width, 0.5 * box.width), abs=0.005)


def test_a_silo_photograph_from_the_command_line(silo_clog_bed, tmp_path):
    from skimage import io

    pos, rad, box = silo_clog_bed
    rb = render_bed(pos, rad, box, px_per_d=PX, seed=2)
    io.imsave(tmp_path / "clog.png", rb.image, check_contrast=False)
    out = tmp_path / "out"
    assert main(["-q", "image", str(tmp_path / "clog.png"), "-o", str(out)]) == 0
    summary = pd.read_csv(out / "summary.csv")
    first = (out / "clog_positions.csv").read_text().splitlines()[0]
    field = {k.strip(): v.strip() for k, v in
             (kv.split("=") for kv in first[len("# granarch image:"):].split(",")
              if "=" in kv)}
    width, ow, ox = (float(field[k].split()[0]) for k in ("width", "outlet_width", "outlet_x"))
    assert ow == pytest.approx(float(summary["outlet_width"][0]))
    tol = str(summary["contact_tol"][0])
    args = ["-q", "static", str(out / "clog_positions.csv"), "--width", str(width),
            "--outlet-width", str(ow), "--outlet-x", str(ox), "--contact-tol", tol,
            "--tie-tol", tol]
    assert main([*args, "-o", str(tmp_path / "static")]) == 0
    same = pd.read_csv(tmp_path / "static" / "arches.csv", dtype={"disks": str})
    mine = pd.read_csv(out / "clog_arches.csv", dtype={"disks": str})
    assert list(same["disks"]) == list(mine["disks"])
    # the box's outlet given on the command line; a box of 4 numbers is refused
    x0, x1, yb = rb.box_px
    a, b = rb.outlet_px
    assert main(["-q", "image", str(tmp_path / "clog.png"), "-o", str(tmp_path / "given"),
                 "--box", str(x0), str(x1), str(yb), str(a), str(b)]) == 0
    assert main(["-q", "image", str(tmp_path / "clog.png"), "-o", str(tmp_path / "bad"),
                 "--box", str(x0), str(x1), str(yb), str(a)]) == 2
    # an outlet that does not fit the base is named
    assert main([*args[:4], "--outlet-width", "9", "-o", str(tmp_path / "wide")]) == 2


def test_positions_with_an_outlet(tmp_path):
    """A disk of a clog hangs into the outlet: outside the box of a flat base, inside the
    silo's."""
    f = tmp_path / "p.csv"
    f.write_text("x,y\n4.0,0.3\n1.0,0.5\n")
    with pytest.raises(PositionsFileError, match="below the base"):
        read_positions_csv(f, width=8.0)
    pos, rad, box = read_positions_csv(f, width=8.0, outlet_width=2.5)
    assert box.has_outlet and box.outlet_edges == (2.75, 5.25)
    with pytest.raises(ValueError, match="outlet"):
        read_positions_csv(f, width=8.0, outlet_width=2.5, outlet_x=0.5)


def test_arch_confidence_tells_the_true_arches(mono_bed, bi_bed, silo_clog_bed):
    """The arches of a photograph that survive 95 % of the redraws of the centres within
    their errors are the true ones: pooled over the three test beds at 30 px per d, two
    photographs each, >= 99 % of them are identical to an arch of the true positions, and
    the arches under 0.95 are identical less often."""
    sure, unsure = [0, 0], [0, 0]
    for pos, rad, box in (mono_bed, bi_bed, silo_clog_bed):
        for photo in (1, 2):
            rb = render_bed(pos, rad, box, px_per_d=PX, seed=photo)
            res = image_arches(rb.image, px_per_d=PX, criterion="lowest")
            conf = res.confidence(samples=40)
            di, ti = match_disks(res.disks[["x", "y"]].to_numpy(), pos, 0.25)
            m = dict(zip(di.tolist(), ti.tolist(), strict=True))
            *_, tab_t, _ = ga.static_arches(pos, rad, box, criterion="lowest",
                                            contact_tol=res.contact_tol,
                                            tie_tol=res.tie_tol)
            renumbered = [[m.get(int(i), -1) for i in arch] for arch in res.table["disks"]]
            for same, c in zip(arches_held(renumbered, tab_t["disks"]), conf, strict=True):
                tally = sure if c >= 0.95 else unsure
                tally[0] += same
                tally[1] += 1
    assert sure[1] > 100 and unsure[1] >= 1
    assert sure[0] / sure[1] >= 0.99
    assert unsure[0] / unsure[1] < sure[0] / sure[1]


def test_arch_confidence_of_exact_positions():
    """Errors far below every gap and margin: each arch is found in every redraw; the
    same seed gives the same confidences; bad arguments are named."""
    from granarch.imaging import arch_confidence

    sim = ga.deposit(n=60, width=6.0, seed=3)
    kw = {"criterion": "random", "seed": 1, "contact_tol": 0.02, "tie_tol": 0.02}
    c = arch_confidence(sim.positions, sim.radii, sim.box, 1e-9, samples=5, **kw)
    *_, table, _ = ga.static_arches(sim.positions, sim.radii, sim.box, **kw)
    assert len(c) == len(table) > 0 and np.all(c == 1.0)
    a = arch_confidence(sim.positions, sim.radii, sim.box, 0.003, samples=20, **kw)
    b = arch_confidence(sim.positions, sim.radii, sim.box, 0.003, samples=20, **kw)
    assert np.array_equal(a, b) and np.all((0 <= a) & (a <= 1))
    for bad, match in (({"samples": 0}, "samples"), ({"rng_seed": -1}, "rng_seed")):
        with pytest.raises(ValueError, match=match):
            arch_confidence(sim.positions, sim.radii, sim.box, 0.001, **bad)
    with pytest.raises(ValueError, match="sigma"):
        arch_confidence(sim.positions, sim.radii, sim.box, [0.001, 0.002])
    with pytest.raises(ValueError, match="sigma"):
        arch_confidence(sim.positions, sim.radii, sim.box, -0.001)


def test_confidence_from_the_command_line(mono_bed, tmp_path):
    from skimage import io

    pos, rad, box = mono_bed
    rb = render_bed(pos, rad, box, px_per_d=PX, seed=4)
    io.imsave(tmp_path / "a.png", rb.image, check_contrast=False)
    assert main(["-q", "image", str(tmp_path / "a.png"), "-o", str(tmp_path / "o"),
                 "--confidence", "10"]) == 0
    arches = pd.read_csv(tmp_path / "o" / "a_arches.csv")
    assert len(arches) > 0 and arches["confidence"].between(0, 1).all()
    assert main(["-q", "image", str(tmp_path / "a.png"), "-o", str(tmp_path / "p"),
                 "--confidence", "-1"]) == 2


@pytest.mark.parametrize("lighting", ["back", "front"])
def test_polydisperse_radii_measured(lighting):
    """Radii spread uniformly over 0.4-0.5 d: no class holds them, so each disk keeps its
    measured radius (``radius_classes="auto"`` finds the spread, ``None`` asks for it); the
    radii within 0.005 d rms (a quarter of the contact tolerance), the centres within the
    0.01 d target."""
    radii = np.random.default_rng(5).uniform(0.4, 0.5, 120)
    sim = ga.random_initial(120, 8.0, 40.0, seed=6, radii=radii)
    sim.settle(300.0)
    rb = render_bed(sim.positions, sim.radii, sim.box, px_per_d=PX, lighting=lighting,
                    seed=1)
    for classes in (None, "auto"):
        d = detect_disks(rb.image, px_per_d=PX, radius_classes=classes)
        di, ti = match_disks(d[["x", "y"]].to_numpy(), sim.positions, 0.25)
        assert len(di) == len(d) == sim.n
        err = np.hypot(*(d[["x", "y"]].to_numpy()[di] - sim.positions[ti]).T)
        assert np.sqrt(np.mean(err**2)) <= 0.01
        r_err = d["radius"].to_numpy()[di] - sim.radii[ti]
        assert np.sqrt(np.mean(r_err**2)) <= 0.005
