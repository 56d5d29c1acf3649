"""Accuracy of the detection and of the arches, against ground truth, on synthetic
photographs; writes ``docs/imaging/accuracy.json``, ``docs/imaging/noise_tolerance.png`` and
``docs/imaging/resolution.png``.

Run: ``python benchmarks/imaging_accuracy.py`` (a few minutes on one core).

The beds (simulated, so the truth is known): a deposited monodisperse bed (300 disks,
12 d wide), a deposited bidisperse one (240 disks, radii 0.5 and 0.35 d), the paper's bed
(512 disks, 13.91 d) after 5 taps at Γ = 0.71 and after 5 at Γ = 4.99, and a silo clog (300
disks, 12 d wide, an outlet of 3 d, discharged until it clogged).

- Detection at 20, 30, 40 px per d, back- and front-lit, image noise SNR 10, and SNR 5 and
  20 at 30 px per d back-lit; three photographs (noise seeds) of each: rms position error [d]
  (scale given, and scale measured), recall, invented disks, radius classes, the outlet, arch
  agreement (same criterion and seed, disks numbered as the truth, an arch identical when it
  is the same set of disks; for the silo, whether the chain closing the outlet is the true
  one; pooled over the three photographs: the arches found over the
  true arches), with the photographs' rule (tie tolerance = contact tolerance,
  ``arch_agreement``) and with the plain criterion (``..._plain``).
- The arches' confidence (redraws of the centres within their errors) against whether they
  are true, at 30 px per d.
- The arches' tolerance of position noise: Gaussian jitter of 0-0.05 d on the true positions,
  at several contact tolerances, with the tie tolerance equal to the contact tolerance and
  with the plain criterion: the fraction of the true arches found.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import granarch as ga
from granarch.imaging import arches_held, image_box, match_disks, positions_arches

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "imaging"
PHOTOS = (1, 2, 3)  # noise seeds of the photographs of each setting
RANDOM_SEEDS = range(10)  # seeds of the random criterion


def beds():
    """name -> (positions, radii, box) of each simulated bed."""
    mono = ga.deposit(n=300, width=12.0, seed=2, height=60.0, max_time=300.0)
    radii = np.where(np.arange(240) % 2 == 0, 0.5, 0.35)
    bi = ga.random_initial(240, 12.0, 60.0, seed=4, radii=radii)
    bi.settle(300.0)
    out = {"mono": (mono.positions, mono.radii, mono.box),
           "bidisperse": (bi.positions, bi.radii, bi.box)}
    paper = ga.deposit(n=512, width=13.91, seed=1)
    for gamma in (0.71, 4.99):
        sim = paper.copy()
        for _ in range(5):
            sim.tap(gamma)
        out[f"paper, Γ = {gamma}"] = (sim.positions, sim.radii, sim.box)
    silo = ga.Silo.fill(300, 12.0, 3.0, seed=3)
    for _ in range(20):
        if silo.run(200.0).clogged:
            break
    else:
        raise RuntimeError("the silo did not clog")
    s = silo.sim
    out["silo clog"] = (s.positions, s.radii, s.box)
    return out


def _pairs(P, R, box, pos, rad, tbox, tol, tie):
    """Arches found and true, summed over the static criteria: ``lowest``, ``random`` (seed
    0) and the random criterion over :data:`RANDOM_SEEDS`."""
    out = {}
    for crit, seeds in (("lowest", [0]), ("random", [0]), ("random_seeds_0_9", RANDOM_SEEDS)):
        found = total = 0
        for seed in seeds:
            kw = {"criterion": "lowest" if crit == "lowest" else "random", "seed": seed,
                  "contact_tol": tol, "tie_tol": tie}
            *_, td, _ = positions_arches(P, R, box, **kw)
            *_, tt, _ = positions_arches(pos, rad, tbox, **kw)
            held = arches_held(tt["disks"], td["disks"])
            found += int(held.sum())
            total += held.size
        out[crit] = (found, total)
    return out


def score(pos, rad, box, ppd, lighting, snr):
    """One setting, :data:`PHOTOS` photographs: the detection's errors and the arches."""
    row = {"px_per_d": ppd, "lighting": lighting, "snr": snr, "photos": len(PHOTOS)}
    errs, errs_free, recall, invented, cls_ok, ppd_free, sig, outlets, blocking = (
        [] for _ in range(9))
    counts = {"arch_agreement": {}, "arch_agreement_plain": {}}
    nominal = np.unique(rad)[::-1]
    for photo in PHOTOS:
        rb = ga.render_bed(pos, rad, box, px_per_d=ppd, lighting=lighting, snr=snr,
                           seed=photo)
        try:
            df = ga.detect_disks(rb.image, px_per_d=ppd)
            free = ga.detect_disks(rb.image)
        except ga.ImageError as exc:  # recorded: a failure is a result of the benchmark
            row.setdefault("errors", []).append(exc.problem)
            continue
        det = df[["x", "y"]].to_numpy()
        di, ti = match_disks(det, pos, 0.25)
        errs.append(np.hypot(*(det[di] - pos[ti]).T))
        fd = free[["x", "y"]].to_numpy()
        fi, fti = match_disks(fd, pos, 0.25)
        errs_free.append(np.hypot(*(fd[fi] - pos[fti]).T))
        ppd_free.append(float(free.attrs["px_per_d"]))
        recall.append(len(di) / len(pos))
        invented.append(int(len(df) - len(di)))
        cls = np.argmin(np.abs(rad[ti][:, None] - nominal[None, :]), axis=1)
        cls_ok.append(float(np.mean(df["radius_class"].to_numpy()[di] == cls)))
        sig.append(float(df.attrs["sigma_pos"]))
        if box.has_outlet:
            outlets.append(df.attrs["outlet"])
            # the clog: the chain closing the outlet, from the photograph and from the truth
            tol_c = ga.imaging.contact_tolerance(df.attrs["sigma_pos"])
            found = ga.blocking_arch(det, df["radius"].to_numpy(), image_box(df),
                                     contact_tol=tol_c)
            m = dict(zip(di.tolist(), ti.tolist(), strict=True))
            blocking.append([m.get(int(i), -1) for i in found]
                            == ga.blocking_arch(pos, rad, box).tolist())
        P, R = pos.copy(), rad.copy()
        P[ti], R[ti] = det[di], df["radius"].to_numpy()[di]
        tol = ga.imaging.contact_tolerance(df.attrs["sigma_pos"])
        row["contact_tol"] = tol
        for key, tie in (("arch_agreement", tol), ("arch_agreement_plain", 0.0)):
            for crit, (f, t) in _pairs(P, R, image_box(df), pos, rad, box, tol, tie).items():
                a, b = counts[key].get(crit, (0, 0))
                counts[key][crit] = (a + f, b + t)
    if errs:
        e, ef = np.concatenate(errs), np.concatenate(errs_free)
        row.update({
            "rms_error_d": float(np.sqrt(np.mean(e**2))), "max_error_d": float(e.max()),
            "rms_error_scale_measured_d": float(np.sqrt(np.mean(ef**2))),
            "px_per_d_measured": ppd_free, "recall": float(np.mean(recall)),
            "recall_min": float(np.min(recall)), "invented": int(np.sum(invented)),
            "radius_class_correct": float(np.min(cls_ok)), "sigma_pos_d": float(np.mean(sig))})
        if outlets:
            row["outlet_width_d"] = [float(o[0]) for o in outlets]
            row["outlet_x_d"] = [float(o[1]) for o in outlets]
            row["blocking_arch_identical"] = [bool(b) for b in blocking]
        for key, c in counts.items():
            row[key] = {crit: f / t for crit, (f, t) in c.items()}
            row[key]["n_true_arches"] = {crit: t for crit, (_, t) in c.items()}
    return row


CONF_BINS = (0.0, 0.5, 0.8, 0.95, 1.0 + 1e-9)  # confidence bins of the calibration


def confidence_calibration(b, samples=40):
    """At 30 px per d, SNR 10, back- and front-lit, the photographs of :data:`PHOTOS`, the
    lowest and the random (seed 0) criterion: each arch of a photograph, by its confidence
    (:func:`granarch.imaging.arch_confidence`), and whether it is a true arch."""
    counts = np.zeros(len(CONF_BINS) - 1, int)
    same = np.zeros(len(CONF_BINS) - 1, int)
    for pos, rad, box in b.values():
        for lighting in ("back", "front"):
            for photo in PHOTOS:
                rb = ga.render_bed(pos, rad, box, px_per_d=30, lighting=lighting, seed=photo)
                df = ga.detect_disks(rb.image, px_per_d=30)
                det = df[["x", "y"]].to_numpy()
                di, ti = match_disks(det, pos, 0.25)
                # the photograph's disks in the true numbering (the random criterion draws
                # in disk order), the undetected ones where they are
                P, R, S = pos.copy(), rad.copy(), np.full(len(pos), df.attrs["sigma_pos"])
                P[ti], R[ti] = det[di], df["radius"].to_numpy()[di]
                S[ti] = df["sigma"].to_numpy()[di]
                for crit in ("lowest", "random"):
                    kw = {"criterion": crit, "seed": 0, "contact_tol": 0.02,
                          "tie_tol": 0.02}
                    *_, td, _ = positions_arches(P, R, image_box(df), **kw)
                    *_, tt, _ = positions_arches(pos, rad, box, **kw)
                    conf = ga.imaging.arch_confidence(P, R, image_box(df), S,
                                                      samples=samples, **kw)
                    true = arches_held(td["disks"], tt["disks"])
                    for t, c in zip(true, conf, strict=True):
                        k = int(np.searchsorted(CONF_BINS, c, side="right")) - 1
                        counts[k] += 1
                        same[k] += t
    return {"bins": list(CONF_BINS[:-1]) + [1.0], "samples": samples,
            "arches": counts.tolist(),
            "identical": [float(s / c) if c else None for s, c in zip(same, counts,
                                                                      strict=True)]}


def jitter(pos, rad, box, sigmas, tols, tie: bool, reps=8):
    out = {}
    for tol in tols:
        kw = {"contact_tol": tol, "tie_tol": tol if tie else 0.0}
        *_, tt, _ = positions_arches(pos, rad, box, **kw)
        vals = []
        for s in sigmas:
            if s == 0:
                vals.append(1.0)
                continue
            found = 0
            for k in range(reps):
                P = pos + np.random.default_rng(k).normal(0, s, pos.shape)
                *_, td, _ = positions_arches(P, rad, box, **kw)
                found += int(arches_held(tt["disks"], td["disks"]).sum())
            vals.append(found / (reps * len(tt["disks"])))
        out[f"{tol:g}"] = vals
    return out


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or "unknown"


def figures(b, rows, jit, jit_plain, sigmas):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(b)
    fig, axes = plt.subplots(1, len(names), figsize=(2.6 * len(names), 3.0), sharey=True)
    for ax, name in zip(axes, names, strict=True):
        for c, (tol, vals) in enumerate(jit[name].items()):
            ax.plot(sigmas, vals, "o-", ms=3, color=f"C{c}", label=f"tolerance {tol} d")
            ax.plot(sigmas, jit_plain[name][tol], "o--", ms=2, lw=0.8, color=f"C{c}",
                    label=f"{tol} d, plain criterion")
        ax.set_xscale("symlog", linthresh=0.001)
        ax.set_xlabel("position noise σ [d]")
        ax.set_title(name, fontsize=9)
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("fraction of arches identical")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(OUT / "noise_tolerance.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
    for ax, lighting in zip(axes, ("back", "front"), strict=True):
        for c, name in enumerate(names):
            pts = sorted((r["px_per_d"], r["arch_agreement"]["random_seeds_0_9"])
                         for r in rows if r["bed"] == name and r["lighting"] == lighting
                         and r["snr"] == 10.0 and "arch_agreement" in r)
            ax.plot(*zip(*pts, strict=True), "o-", ms=4, color=f"C{c}", label=name)
        ax.axhline(0.98, color="k", lw=0.6, ls=":")
        ax.set_xlabel("resolution [px per d]")
        ax.set_title(f"{lighting}-lit, SNR 10", fontsize=9)
    axes[0].set_ylabel("fraction of arches identical")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "resolution.png", dpi=90)
    plt.close(fig)


def main():
    t0 = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    b = beds()
    rows = []
    for name, (pos, rad, box) in b.items():
        settings = [(ppd, lighting, 10.0) for ppd in (20, 30, 40)
                    for lighting in ("back", "front")]
        settings += [(30, "back", 5.0), (30, "back", 20.0)]
        for ppd, lighting, snr in settings:
            r = score(pos, rad, box, ppd, lighting, snr)
            r["bed"] = name
            rows.append(r)
            print(name, ppd, lighting, snr, {k: r.get(k) for k in (
                "rms_error_d", "recall", "invented")}, r.get("arch_agreement"), flush=True)
    sigmas = [0.0, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05]
    tols = [0.005, 0.02, 0.05]
    calib = confidence_calibration(b)
    print("confidence", calib, flush=True)
    jit = {name: jitter(*b[name], sigmas, tols, True) for name in b}
    jit_plain = {name: jitter(*b[name], sigmas, tols, False) for name in b}
    info = {name: {"n_disks": int(len(p)), "width_d": float(bx.width),
                   "outlet_width_d": float(bx.outlet_width)} for name, (p, _, bx) in b.items()}
    (OUT / "accuracy.json").write_text(json.dumps(
        {"cpu": _cpu(), "seconds": round(time.perf_counter() - t0, 1), "beds": info,
         "detection": rows, "confidence": calib, "jitter": {"sigma_d": sigmas, "agreement": jit,
                                       "agreement_plain": jit_plain},
         "notes": "arch agreement: the true arches (sets of disks) found over the true "
                  "arches, pooled over the photographs; 'lowest', 'random' (seed 0) and "
                  "'random_seeds_0_9' (seeds 0-9 pooled); contact tolerance 0.02 d, tie "
                  "tolerance = contact tolerance, '_plain': the plain criterion (tie_tol 0); "
                  "jitter: 8 draws of Gaussian noise of sigma_d on each coordinate of the "
                  "true positions, pooled"},
        indent=1, ensure_ascii=False))
    figures(b, rows, jit, jit_plain, sigmas)
    print("wrote", OUT / "accuracy.json", OUT / "noise_tolerance.png", OUT / "resolution.png",
          f"in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
