"""Accuracy of the detection and of the arches, against ground truth, on synthetic
photographs; writes ``docs/imaging/accuracy.json`` and ``docs/imaging/noise_tolerance.png``.

Run: ``python benchmarks/imaging_accuracy.py`` (a few minutes on one core).

- Detection at 20, 30, 40 px per d, back- and front-lit, image noise SNR 5, 10, 20: rms
  position error [d] (scale given, and scale measured), recall, invented disks, radius
  classes, arch agreement (same criterion and seed, disks numbered as the truth, an arch
  identical when it is the same set of disks), with the photographs' rule (tie tolerance =
  contact tolerance, ``arch_agreement``) and with the plain criterion (``..._plain``).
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
from granarch.imaging import arch_agreement, match_disks, positions_arches

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "imaging"


def beds():
    mono = ga.deposit(n=300, width=12.0, seed=2, height=60.0, max_time=300.0)
    radii = np.where(np.arange(240) % 2 == 0, 0.5, 0.35)
    bi = ga.random_initial(240, 12.0, 60.0, seed=4, radii=radii)
    bi.settle(300.0)
    return {"mono": (mono.positions, mono.radii, mono.box),
            "bidisperse": (bi.positions, bi.radii, bi.box)}


def score(pos, rad, box, ppd, lighting, snr, seed=1):
    rb = ga.render_bed(pos, rad, box, px_per_d=ppd, lighting=lighting, snr=snr, seed=seed)
    row = {"px_per_d": ppd, "lighting": lighting, "snr": snr}
    for given in (True, False):
        try:
            df = ga.detect_disks(rb.image, px_per_d=ppd if given else None)
        except ga.ImageError as exc:  # recorded: a failure is a result of the benchmark
            row["scale_given" if given else "scale_measured"] = {"error": exc.problem}
            continue
        det = df[["x", "y"]].to_numpy()
        di, ti = match_disks(det, pos, 0.25)
        err = np.hypot(*(det[di] - pos[ti]).T)
        key = "scale_given" if given else "scale_measured"
        row[key] = {"rms_error_d": float(np.sqrt(np.mean(err**2))),
                    "max_error_d": float(err.max()),
                    "recall": len(di) / len(pos), "invented": int(len(df) - len(di)),
                    "px_per_d_measured": float(df.attrs["px_per_d"])}
        if given:
            nominal = np.unique(rad)[::-1]
            cls = np.argmin(np.abs(rad[ti][:, None] - nominal[None, :]), axis=1)
            row["radius_class_correct"] = float(np.mean(
                df["radius_class"].to_numpy()[di] == cls))
            P = pos.copy()
            R = rad.copy()
            P[ti] = det[di]
            R[ti] = df["radius"].to_numpy()[di]
            tol = ga.imaging.contact_tolerance(df.attrs["sigma_pos"])
            for key, tie in (("arch_agreement", tol), ("arch_agreement_plain", 0.0)):
                ag = {}
                for crit in ("random", "lowest"):
                    kw = {"criterion": crit, "contact_tol": tol, "tie_tol": tie}
                    *_, td, _ = positions_arches(P, R, ga.Box(width=df.attrs["width"]), **kw)
                    *_, tt, _ = positions_arches(pos, rad, box, **kw)
                    ag[crit] = arch_agreement(td["disks"], tt["disks"])
                    ag[f"n_true_arches_{crit}"] = len(tt["disks"])
                # the random criterion over ten seeds: less of the luck of one draw
                ags = []
                for seed in range(10):
                    kw = {"seed": seed, "contact_tol": tol, "tie_tol": tie}
                    *_, td, _ = positions_arches(P, R, ga.Box(width=df.attrs["width"]), **kw)
                    *_, tt, _ = positions_arches(pos, rad, box, **kw)
                    ags.append(arch_agreement(td["disks"], tt["disks"]))
                ag["random_mean_seeds_0_9"] = float(np.mean(ags))
                row[key] = ag
            row["contact_tol"] = tol
            row["sigma_pos_d"] = float(df.attrs["sigma_pos"])
    return row


def jitter(pos, rad, box, sigmas, tols, tie: bool, reps=8):
    out = {}
    for tol in tols:
        kw = {"contact_tol": tol, "tie_tol": tol if tie else 0.0}
        *_, tt, _ = positions_arches(pos, rad, box, **kw)
        vals = []
        for s in sigmas:
            ags = [arch_agreement(positions_arches(
                pos + np.random.default_rng(k).normal(0, s, pos.shape), rad, box,
                **kw)[3]["disks"], tt["disks"]) if s > 0 else 1.0
                for k in range(reps if s > 0 else 1)]
            vals.append(float(np.mean(ags)))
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


def main():
    t0 = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    b = beds()
    rows = []
    for name, (pos, rad, box) in b.items():
        for ppd in (20, 30, 40):
            for lighting in ("back", "front"):
                r = score(pos, rad, box, ppd, lighting, 10.0)
                r["bed"] = name
                rows.append(r)
                print(name, ppd, lighting, r["scale_given"], r.get("arch_agreement"),
                      r.get("arch_agreement_plain"))
        for snr in (5.0, 20.0):
            r = score(pos, rad, box, 30, "back", snr)
            r["bed"] = name
            rows.append(r)
            print(name, "snr", snr, r["scale_given"], r.get("arch_agreement"),
                  r.get("arch_agreement_plain"))
    sigmas = [0.0, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05]
    tols = [0.005, 0.02, 0.05]
    jit = {name: jitter(*b[name], sigmas, tols, True) for name in b}
    jit_plain = {name: jitter(*b[name], sigmas, tols, False) for name in b}
    (OUT / "accuracy.json").write_text(json.dumps(
        {"cpu": _cpu(), "seconds": round(time.perf_counter() - t0, 1),
         "detection": rows, "jitter": {"sigma_d": sigmas, "agreement": jit,
                                       "agreement_plain": jit_plain},
         "notes": "arch agreement: fraction of the true arches (sets of disks) found; "
                  "random criterion, seed 0, unless named; tie tolerance = contact "
                  "tolerance, '_plain': the plain criterion (tie_tol 0); jitter: mean over "
                  "8 draws of Gaussian noise of sigma_d on each coordinate of the true "
                  "positions"},
        indent=1))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
    for ax, name in zip(axes, b, strict=True):
        for c, (tol, vals) in enumerate(jit[name].items()):
            ax.plot(sigmas, vals, "o-", ms=3, color=f"C{c}", label=f"tolerance {tol} d")
            ax.plot(sigmas, jit_plain[name][tol], "o--", ms=2, lw=0.8, color=f"C{c}",
                    label=f"{tol} d, plain criterion")
        ax.set_xscale("symlog", linthresh=0.001)
        ax.set_xlabel("position noise σ [d]")
        ax.set_title(f"{name} bed")
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("fraction of arches identical")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "noise_tolerance.png", dpi=90)
    print("wrote", OUT / "accuracy.json", OUT / "noise_tolerance.png")


if __name__ == "__main__":
    main()
