"""Post-processing of a demo's run folder: the paper's figures from ``summary.json`` and
``plot_data.h5``.

    python -m fe2dem.plots OUT          # the pictures of the run in OUT

A demo writes ``plot_data.h5`` (one group per case, in the order of
``summary["cases"]``, plus the demo's constants as attributes) at the end of every run
(:func:`fe2dem.demo.finish`) and, with ``--plots``, calls :func:`draw` on it: the
pictures are the same whether drawn by the demo or later from the folder. Stresses are
plotted compression positive, as in the paper (the solver is tension positive).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from . import analytical as an
from . import strict_json

DATA = "plot_data.h5"


# ------------------------------------------------------------------ plot data file
def _write_group(group, data: dict) -> None:
    for key, value in data.items():
        if isinstance(value, dict):
            _write_group(group.create_group(str(key), track_order=True), value)
        elif value is not None:
            group.create_dataset(str(key), data=np.asarray(value))


def _read_group(group) -> dict:
    import h5py
    return {k: (_read_group(v) if isinstance(v, h5py.Group) else v[()])
            for k, v in group.items()}


def write_data(out, cases: list[dict], constants: dict) -> Path:
    """Write ``plot_data.h5`` in ``out``: group ``cases/<i>`` per case (nested dicts as
    groups, arrays and lists as datasets, ``None`` left out), ``constants`` as
    attributes of the root."""
    import h5py
    path = Path(out) / DATA
    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update(constants)
        group = f.create_group("cases", track_order=True)
        for i, case in enumerate(cases):
            _write_group(group.create_group(str(i), track_order=True), case)
    return path


def read_data(out) -> tuple[dict, list[dict]]:
    """(constants, cases) of ``plot_data.h5`` in ``out``."""
    import h5py
    with h5py.File(Path(out) / DATA, "r") as f:
        cases = [_read_group(f["cases"][k]) for k in sorted(f["cases"], key=int)]
        return dict(f.attrs), cases


# ------------------------------------------------------------------ figures
def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path, dpi: int) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    fig.clf()
    _pyplot().close(fig)


def _radii(summary: dict, constants: dict):
    """r0, r1, beta, sigma0 of a hollow disk or sphere run and 400 radii across its wall."""
    r0, r1 = constants["r0"], constants["r1"]
    return r0, r1, summary["beta"], summary["sigma0"], np.linspace(r0, r1, 400)


def _label_radial(axes, labels) -> None:
    """x = r / r0 and the y labels of radial profiles, with their legends."""
    for a, lab in zip(axes, labels):
        a.set_xlabel("r / r0")
        a.set_ylabel(lab)
        a.legend(fontsize=7)


def hollow_disk(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``profiles.png`` (Fig. 10: T, σ_r, σ_θ, σ_rθ against r, Eqs. 28-29) and
    ``fields.png`` (T, |u| and the maximum shear strain of the last case)."""
    plt = _pyplot()
    r0, r1, beta, sigma0, rr = _radii(summary, constants)
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    for case, p in zip(summary["cases"], data):
        T0, E = case["T0"], case["E"]
        er, et = an.hollow_disk_stress(rr, T0, E, beta, r0, r1, sigma0=sigma0)
        line = ax[0, 0].plot(rr / r0, an.hollow_disk_temperature(rr, T0, r0, r1),
                             label=f"Eq. 28, T0={T0:g}")[0]
        ax[0, 0].plot(p["rc"] / r0, p["T_ring"], "o", ms=3, color=line.get_color())
        for a, ex, sim in ((ax[0, 1], er, p["sr"]), (ax[1, 0], et, p["st"])):
            a.plot(rr / r0, -ex / 1e3, color=line.get_color(), label=f"Eq. 29, T0={T0:g}")
            a.plot(p["rc"] / r0, -sim / 1e3, "o", ms=3, color=line.get_color())
        ax[1, 1].plot(p["rc"] / r0, -p["srt"], "o-", ms=3, color=line.get_color(),
                      label=f"T0={T0:g}")
    _label_radial(ax.flat, ("T [°C]", "σ_r [kPa] (compression +)",
                            "σ_θ [kPa] (compression +)", "σ_rθ [Pa]"))
    fig.suptitle(f"hollow disk, {summary['material']}: symbols simulated (ring averages), "
                 "lines analytical")
    _save(fig, out / "profiles.png", 120)

    p = data[-1]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    for a, val, lab in ((ax[0], p["T"], "T [°C]"),
                        (ax[1], np.hypot(p["U"][:, 0], p["U"][:, 1]), "|u| [m]"),
                        (ax[2], p["shear"], "max shear strain")):
        m = a.tricontourf(p["X"][:, 0], p["X"][:, 1], val, levels=20)
        fig.colorbar(m, ax=a, label=lab)
        a.set_aspect("equal")
        a.add_patch(plt.Circle((0, 0), r0, color="w"))
    fig.suptitle(f"T0 = {summary['cases'][-1]['T0']:g} °C (Gauss-point values)")
    _save(fig, out / "fields.png", 120)


def _bar_exact(what, xx, key, case, beta, T_b, L):
    """Eq. 26 (T) or Eq. 27b (u [mm]) at time ``key`` ("steady": t -> infinity)."""
    if what == "T":
        if key != "steady":
            return an.bar_temperature(xx, float(key), case, T_b, L)
        return T_b * xx / L if case == 1 else np.full_like(xx, T_b)
    if key != "steady":
        return an.bar_displacement(xx, float(key), case, beta, T_b, L) * 1e3
    return beta * T_b * (xx ** 2 / 2 - xx / 2) * 1e3 if case == 1 else 0 * xx


def bar_1d(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``bar_temperature.png``, ``bar_displacement.png`` (Figs. 5-6, Eqs. 26, 27b) and
    ``bar_stress.png`` (Fig. 7, Eq. 27a)."""
    plt = _pyplot()
    L, T_b, beta = constants["L"], constants["T_b"], summary["beta"]
    xx = np.linspace(0, L, 201)
    for name, what in (("temperature", "T"), ("displacement", "u")):
        fig, axes = plt.subplots(1, len(data), figsize=(6 * len(data), 4.3), squeeze=False)
        for ax, c, pl in zip(axes[0], summary["cases"], data):
            case = c["case"]
            for key, p in pl["profiles"].items():
                ys = p["T_gauss"] if what == "T" else p["ux_gauss"] * 1e3
                lab = f"t = {float(key):g} s" if key != "steady" else "steady"
                line_ = ax.plot(xx, _bar_exact(what, xx, key, case, beta, T_b, L), lw=1)[0]
                ax.plot(pl["X"][:, 0], ys, "o", ms=3, color=line_.get_color(), label=lab)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("T [°C]" if what == "T" else "u_x [mm]")
            ax.set_title(f"case {case}: symbols FEMxDEM (Gauss points), lines Eq. "
                         f"{'26' if what == 'T' else '27b'}", fontsize=9)
            ax.legend(fontsize=7)
        _save(fig, out / f"bar_{name}.png", 110)

    fig, ax = plt.subplots(figsize=(6, 4.3))
    tt = np.linspace(1e-3, summary["t_end"], 300)
    for c, pl in zip(summary["cases"], data):
        case, h = c["case"], pl["history"]
        ex = [-an.bar_thermal_stress(t, case, beta, c["Kx_D1111_Pa"], T_b, L) / 1e3 for t in tt]
        line_ = ax.plot(tt, ex, lw=1, label=f"Eq. 27a, case {case}")[0]
        ax.plot(h["t"][:-1:2], -np.asarray(h["dsx"][:-1:2]) / 1e3, "o", ms=3,
                color=line_.get_color(), label=f"FEMxDEM, case {case}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("thermal stress -Δσ_x [kPa] (compression +)")
    ax.set_title(f"bar, {summary['material']}, K_x = D_1111", fontsize=9)
    ax.legend(fontsize=7)
    _save(fig, out / "bar_stress.png", 110)


def _betas(summary: dict) -> list:
    return list(dict.fromkeys(c["beta"] for c in summary["cases"]))


def _displacement_fields(fig, axes, items, title) -> None:
    """|u| contours and arrows at the Gauss points, one panel per (case, data) item."""
    for a, (c, p) in zip(axes, items):
        X, U = p["X"], p["U"]
        m = a.tricontourf(X[:, 0], X[:, 1], np.hypot(U[:, 0], U[:, 1]) * 1e3, levels=20)
        a.quiver(X[:, 0], X[:, 1], U[:, 0], U[:, 1], color="w", width=0.004)
        fig.colorbar(m, ax=a, label="|u| [mm]")
        a.set_aspect("equal")
        a.set_title(title(c), fontsize=9)


def granular_column(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``column_nsr_nst.png`` (Figs. 14-15), ``column_cv_1to1.png`` (CVR against CVT),
    ``column_corner.png`` (Fig. 17), ``column_displacement.png`` (Fig. 16)."""
    plt = _pyplot()
    betas, cases = _betas(summary), list(zip(summary["cases"], data))
    style = {"CSR": "C0-", "CST": "C1-", "CVR": "C2-", "CVT": "C3-"}
    fig, ax = plt.subplots(len(betas), 2, figsize=(11, 3.8 * len(betas)), squeeze=False)
    for i, beta in enumerate(betas):
        for c, p in cases:
            if c["beta"] == beta:
                for j, side in enumerate(("NSR", "NST")):
                    ax[i, j].plot(p["hist"]["t_h"], np.asarray(p["hist"][side]) / 1e3,
                                  style[c["case"]], label=c["case"])
        for a, lab in zip(ax[i], ("NSR", "NST")):
            a.set_xlabel("t [h]")
            a.set_ylabel(f"{lab} [kPa] (compression +)")
            a.set_title(f"{lab}, beta = {beta:g} /K", fontsize=9)
            a.legend(fontsize=7)
    _save(fig, out / "column_nsr_nst.png", 100)

    by = {(c["case"], c["beta"]): p for c, p in cases}
    pairs = [beta for beta in betas if ("CVR", beta) in by and ("CVT", beta) in by]
    if pairs:
        fig, ax = plt.subplots(figsize=(4.6, 4.4))
        lo, hi = np.inf, -np.inf
        for beta in pairs:
            a = np.asarray(by[("CVR", beta)]["hist"]["NSR"]) / 1e3
            c = np.asarray(by[("CVT", beta)]["hist"]["NST"]) / 1e3
            ax.plot(a, c, "o", ms=3, label=f"beta = {beta:g}")
            lo, hi = min(lo, a.min(), c.min()), max(hi, a.max(), c.max())
        ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="1:1")
        ax.set_xlabel("NSR of CVR [kPa]")
        ax.set_ylabel("NST of CVT [kPa]")
        ax.legend(fontsize=7)
        _save(fig, out / "column_cv_1to1.png", 100)

    fig, ax = plt.subplots(figsize=(6, 3.8))       # u_x = 0 at the corner: rollers
    for c, p in cases:
        ls = "-" if c["beta"] == betas[-1] else ":"
        ax.plot(p["hist"]["t_h"], np.asarray(p["hist"]["corner"])[:, 1] * 1e3,
                style[c["case"]][:2] + ls, label=f"{c['case']}, beta={c['beta']:g}")
    ax.set_xlabel("t [h]")
    ax.set_ylabel("top-right corner u_y [mm]")
    ax.legend(fontsize=7)
    _save(fig, out / "column_corner.png", 100)

    last = [(c, p) for c, p in cases if c["beta"] == betas[-1]]
    fig, ax = plt.subplots(1, len(last), figsize=(3.8 * len(last), 3.6), squeeze=False)
    _displacement_fields(fig, ax[0], last,
                         lambda c: f"{c['case']} after {summary['cycles']} cycles")
    _save(fig, out / "column_displacement.png", 100)


def _rose(a, p) -> None:
    """Orientation histograms of the observed RVE's major axes, before and after."""
    bins = np.linspace(0, 2 * np.pi, 37)
    for th, lab, style in ((p["th0"], "initial", dict(alpha=0.35)),
                           (p["th1"], "after cycling", dict(fill=False, edgecolor="k"))):
        both = np.concatenate([th, th + np.pi])           # axes have no direction
        cnt, _ = np.histogram(both, bins)
        a.bar(0.5 * (bins[1:] + bins[:-1]), cnt / cnt.sum(), width=bins[1] - bins[0],
              label=lab, **style)


def anisotropy(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``aniso_nsr_corner.png`` (Fig. 19), ``aniso_void_ratio.png`` (Fig. 20),
    ``aniso_orientation.png`` (Figs. 18, 21)."""
    plt = _pyplot()
    betas, cases = _betas(summary), list(zip(summary["cases"], data))
    colour = {"A": "C0", "B": "C1", "C": "C2"}
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    for c, p in cases:
        h = p["hist"]
        ls = "-" if c["beta"] == betas[0] else "--"
        lab = f"RVE {c['rve']}, beta={c['beta']:g}"
        ax[0].plot(h["t_h"], np.asarray(h["NSR"]) / 1e3, ls, color=colour[c["rve"]], label=lab)
        ax[1].plot(h["t_h"], np.asarray(h["corner"])[:, 1] * 1e3, ls, color=colour[c["rve"]],
                   label=lab)
    ax[0].set_ylabel("NSR [kPa] (compression +)")
    ax[1].set_ylabel("top-right corner u_y [mm]")
    for a in ax:
        a.set_xlabel("t [h]")
        a.legend(fontsize=7)
    _save(fig, out / "aniso_nsr_corner.png", 100)

    last = [(c, p) for c, p in cases if c["beta"] == betas[-1]]
    fig, ax = plt.subplots(1, len(last), figsize=(3.8 * len(last), 3.5), squeeze=False)
    for a, (c, p) in zip(ax[0], last):
        m = a.tricontourf(p["X"][:, 0], p["X"][:, 1], p["void1"] - p["void0"], levels=12)
        fig.colorbar(m, ax=a, label="change of void ratio")
        a.set_aspect("equal")
        a.set_title(f"RVE {c['rve']}: e after cycling - e0 (e0 = {p['void0'].mean():.4f})",
                    fontsize=8)
    _save(fig, out / "aniso_void_ratio.png", 100)

    fig, ax = plt.subplots(1, len(last), figsize=(3.6 * len(last), 3.8), squeeze=False,
                           subplot_kw={"projection": "polar"})
    for a, (c, p) in zip(ax[0], last):
        _rose(a, p)
        a.set_title(f"RVE {c['rve']}: major-axis orientations", fontsize=9)
        a.set_yticklabels([])
    ax[0, 0].legend(fontsize=7, loc="lower left")
    _save(fig, out / "aniso_orientation.png", 100)


def hollow_sphere(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``profiles.png``: T, σ_r and the mean hoop stress against r at the Gauss points,
    with the closed form (fe2dem.analytical.hollow_sphere_*)."""
    plt = _pyplot()
    r0, r1, beta, sigma0, rr = _radii(summary, constants)
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    for case, p in zip(summary["cases"], data):
        T0, E, nu = case["T0"], case["E"], case["nu"]   # DEM: from the element tests
        er, et = an.hollow_sphere_stress(rr, T0, E, nu, beta, r0, r1, sigma0=sigma0)
        exact = (an.hollow_sphere_temperature(rr, T0, r0, r1), -er / 1e3, -et / 1e3)
        for a, ex, sim in zip(ax, exact, (p["T"], -p["srr"] / 1e3, -p["stt"] / 1e3)):
            line = a.plot(rr / r0, ex, label=f"exact, T0={T0:g}")[0]
            a.plot(p["r"] / r0, sim, ".", ms=2, color=line.get_color())
    _label_radial(ax, ("T [°C]", "σ_r [kPa] (compression +)", "σ_t [kPa] (compression +)"))
    fig.suptitle(f"hollow sphere (octant), {summary['material']}: dots Gauss points, "
                 "lines Timoshenko & Goodier")
    _save(fig, out / "profiles.png", 120)


def energy_pile(out: Path, summary: dict, constants: dict, data: list[dict]) -> None:
    """``cycles.png``: pile temperature, head settlement and the radial stress in the soil
    at the shaft against time."""
    plt = _pyplot()
    p = data[0]
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    for a, key, scale, lab in ((ax[0], "T_pile", 1.0, "mean pile temperature [°C]"),
                               (ax[1], "settlement_m", 1e3, "head settlement [mm]"),
                               (ax[2], "radial_stress_Pa", 1e-3,
                                "radial stress at the shaft [kPa] (compression +)")):
        a.plot(p["t_h"], scale * p[key], "o-", ms=3)
        a.set_xlabel("t [h]")
        a.set_ylabel(lab)
    fig.suptitle(f"energy pile, {summary['soil']} soil, {summary['cycles']} cycles of "
                 f"dT = {summary['dT']:g} K")
    _save(fig, out / "cycles.png", 120)


FIGURES = {"energy_pile": energy_pile, "hollow_disk": hollow_disk, "bar_1d": bar_1d, "granular_column": granular_column,
           "anisotropy": anisotropy, "hollow_sphere": hollow_sphere}


def draw(out, summary: dict | None = None) -> list[str]:
    """Draw the pictures of the run in ``out`` (its ``summary.json`` unless ``summary``
    is given) from its ``plot_data.h5``; returns the names of the files written."""
    out = Path(out)
    if summary is None:
        summary = strict_json.loads((out / "summary.json").read_text())
    demo = (summary.get("run") or {}).get("demo")
    if demo not in FIGURES:
        raise ValueError(f"{out}: no pictures for demo {demo!r} (one of {sorted(FIGURES)})")
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")}
    constants, data = read_data(out)
    FIGURES[demo](out, summary, constants, data)
    return sorted(p.name for p in out.glob("*.png")
                  if before.get(p.name) != p.stat().st_mtime_ns)


def main(argv=None) -> int:
    """``python -m fe2dem.plots OUT``: one line per picture, or one error line."""
    parser = argparse.ArgumentParser(
        prog="python -m fe2dem.plots",
        description="Draw a finished demo run's pictures from its summary.json and "
                    f"{DATA} (the same as the demo's --plots).")
    parser.add_argument("out", metavar="OUT", help="the demo's output folder (--out)")
    out = Path(parser.parse_args(sys.argv[1:] if argv is None else argv).out)
    if not (out / "summary.json").is_file() or not (out / DATA).is_file():
        print(f"fe2dem.plots: error: {out} holds no summary.json and {DATA} of a "
              "finished demo run", file=sys.stderr)
        return 1
    for name in draw(out):
        print(out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
