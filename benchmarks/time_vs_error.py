"""Run time against error for the FEM x DEM hollow disk (Eqs. 28-29) and bar (Eqs. 26-27).

Hollow disk: sweeps the knobs that trade cost for accuracy — mesh size, element, grains
per RVE, DEM equilibrium tolerance, DEM loading rate, Newton tolerance and tangent, and
the three savings per Newton iteration (warm start, tangent predictor, FIRE relaxation)
— one at a time around a base configuration, running ``demos/hollow_disk.py`` for each,
and records wall time, DEM steps, Newton iterations and the errors of T and of the
ring-averaged σ_r, σ_θ (outside the inner 10 % of the wall, in % of the maximum thermal
stress). Bar (``demos/bar_1d.py --cases 1``, square-lattice DEM RVEs): time step and
mesh, with the errors of T (Eq. 26), u and σ_x (Eq. 27a) over the transient. Writes
``benchmarks/results/time_vs_error.csv`` (column ``case``) and a PNG of error against
wall time with the Pareto fronts, and names, per case, the fastest run under 1 %, 5 %
and 10 % stress error.

    python benchmarks/time_vs_error.py --quick   # a few minutes
    python benchmarks/time_vs_error.py           # full sweep

The analytical material (``--material elastic``) is swept over the mesh as well: its
error is the discretisation error alone, the floor under the DEM runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _runner import run_demo, write_csv

RESULTS = Path(__file__).resolve().parent / "results"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sweep")
    args = ap.parse_args()
    base = {"--n-radial": "4", "--n-circ": "16", "--packing": "disks_random_100_20kPa.h5",
            "--T0": "50"}
    sweeps = {
        "mesh": [{"--n-radial": a, "--n-circ": b} for a, b in
                 (("2", "8"), ("4", "16"), ("6", "24")) + ((("8", "32"),) if not args.quick else ())],
        "grains": [{"--packing": "disks_random_400_20kPa.h5"}],
        "element": [{"--element": e} for e in ("Q1", "Q2")],
        "dem_ftol": [{"--dem-ftol": v} for v in ("1e-4", "1e-5")],
        "loading_rate": [{"--strain-per-step": v} for v in ("2e-5", "5e-6")],
        "newton_tol": [{"--eps-f": v} for v in ("0.05", "0.001")],
        "tangent": [{"--tangent": "material"}],
        # the per-iteration savings of issue #6, each switched off alone
        "warm_start": [{"--no-warm-start": ""}],
        "predictor": [{"--no-predictor": ""}],
        "relaxation": [{"--relaxation": "damped"}],
    }
    if args.quick:
        sweeps["dem_ftol"] = sweeps["dem_ftol"][:1]
        sweeps["loading_rate"] = sweeps["loading_rate"][:1]
    runs = [("base", {})] + [(k, o) for k, opts in sweeps.items() for o in opts]
    runs += [("elastic", {"--material": "elastic", "--n-radial": a, "--n-circ": b})
             for a, b in (("2", "8"), ("4", "16"), ("8", "32"))]
    runs += [("elastic_element", {"--material": "elastic", "--element": e})
             for e in ("Q1", "Q2")]
    rows = []
    for knob, opts in runs:
        o = dict(base, **opts)
        label = " ".join(f"{k} {v}" for k, v in opts.items()) or "base"
        try:
            s = run_demo([x for kv in o.items() for x in kv if x != ""], threads=2)
        except RuntimeError as e:
            print(f"{knob}: {label}: FAILED ({str(e).splitlines()[-1][:200]})", flush=True)
            continue
        c = s["cases"][0]
        row = dict(case="hollow_disk", knob=knob, setting=label.replace(",", ";"),
                   material=s["material"],
                   cells=s["cells"], grains=s.get("rve", {}).get("grains", 0),
                   wall_s=round(c["wall_s"], 3), newton=c["newton_iterations"],
                   dem_steps=c["dem_steps_total"], error_T=c["error_T_max_rel"],
                   error_sigma_r=c["error_sigma_r_ring_outer90"],
                   error_sigma_theta=c["error_sigma_theta_ring_outer90"])
        row["error_stress"] = max(row["error_sigma_r"], row["error_sigma_theta"])
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    rows += bar_rows(args.quick)
    write_csv(RESULTS / "time_vs_error.csv", rows)

    fronts = {}
    for case in ("hollow_disk", "bar"):
        dem = sorted((r for r in rows if r["material"] == "dem" and r["case"] == case),
                     key=lambda r: r["wall_s"])
        front, best = [], float("inf")
        for r in dem:
            if r["error_stress"] < best:
                front.append(r)
                best = r["error_stress"]
        fronts[case] = front
        for tol in (0.01, 0.05, 0.10):
            ok = [r for r in dem if r["error_stress"] <= tol]
            pick = ok[0] if ok else None
            print(f"{case}: fastest DEM run under {100 * tol:.0f} % stress error: "
                  + (f"{pick['knob']} ({pick['setting']}), {pick['wall_s']} s, "
                     f"{100 * pick['error_stress']:.2f} %" if pick else "none"))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(13, 5))
        for ax, case, ylabel in (
                (axes[0], "hollow_disk", "σ error outside inner 10 % [% of max thermal stress]"),
                (axes[1], "bar", "σ_x error over the transient [% of Eq. 27a's maximum]")):
            for mat, mk in (("dem", "o"), ("elastic", "s")):
                pts = [r for r in rows if r["material"] == mat and r["case"] == case]
                if not pts:
                    continue
                ax.loglog([r["wall_s"] for r in pts], [100 * r["error_stress"] for r in pts],
                          mk, label=mat)
                for r in pts:
                    ax.annotate(r["setting"] if r["knob"] != "elastic" else f"{r['cells']} cells",
                                (r["wall_s"], 100 * r["error_stress"]), fontsize=6)
            front = fronts[case]
            ax.loglog([r["wall_s"] for r in front], [100 * r["error_stress"] for r in front],
                      "k--", label="Pareto front (DEM)")
            ax.set_title(case.replace("_", " "))
            ax.set_xlabel("wall time of the case [s]")
            ax.set_ylabel(ylabel)
            ax.legend()
        fig.tight_layout()
        fig.savefig(RESULTS / "time_vs_error.png", dpi=120)
    except ImportError:
        pass


def bar_rows(quick: bool) -> list[dict]:
    """The bar (case 1, DEM square-lattice RVEs) against its time step and mesh."""
    base = {"--cases": "1", "--dt": "0.01", "--nx": "10"}
    sweeps = [("base", {}), ("time_step", {"--dt": "0.02"}), ("time_step", {"--dt": "0.005"}),
              ("mesh", {"--nx": "5"}), ("mesh", {"--nx": "20"})]
    if quick:
        sweeps = sweeps[:2] + sweeps[3:4]
    sweeps += [("elastic", {"--material": "elastic", "--nx": n}) for n in ("5", "10", "20")]
    rows = []
    for knob, opts in sweeps:
        o = dict(base, **opts)
        label = " ".join(f"{k} {v}" for k, v in opts.items()) or "base"
        try:
            s = run_demo([x for kv in o.items() for x in kv], threads=2, demo="bar_1d.py")
        except RuntimeError as e:
            print(f"bar {knob}: {label}: FAILED ({str(e).splitlines()[-1][:200]})", flush=True)
            continue
        c = s["cases"][0]
        row = dict(case="bar", knob=knob, setting=label, material=s["material"],
                   cells=s["cells"], grains=s.get("rve", {}).get("grains", 0),
                   wall_s=round(c["wall_s"], 3), newton=c["newton_iterations_total"],
                   dem_steps=c.get("dem_steps_total", 0), error_T=c["error_T_max_rel"],
                   error_sigma_r="", error_sigma_theta="",
                   error_stress=c["error_sigma_x_max_rel"])
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    return rows


if __name__ == "__main__":
    main()
