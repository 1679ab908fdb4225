"""What the modal fidelity's contact stations change and cost (docs/solid.md, "Contact
stations"); prints JSON.

    python benchmarks/bench_contact_stations.py [--spacing-mm 100] [--designs multileaf-8,taper-4leaf]

For each design, the modal fidelity (coarse) with the tip pads only and with stations
``--spacing-mm`` apart, quasi-static from the free shape to nine deflections from the
rebound limit to 60 % of the jounce limit (``preload``): the force of each and their
ratio, the stations closed and the deepest; the peak von Mises at 40 mm and 60 % of the
jounce limit; and the wall time per 1 ms step of a 5 Hz ±3 mm cycle about 40 mm with the
FMU's step control.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np

from leafspring_fmu import LeafSpring, rig
from leafspring_fmu.substeps import StepControl


def quasi_static(spring) -> list:
    """(z mm, Fz N, stations closed, deepest station mm, peak von Mises MPa) per deflection."""
    d, st = spring.design, spring.structure
    n_pads = 2 * (len(d.leaves) - 1)
    rows = []
    for z in np.linspace(-d.rebound_limit, 0.6 * d.jounce_limit, 9):
        spring.preload(z)
        gap = st.evaluate(spring.state.u, spring.state.v, spring.state, 1.0)["contact"].gap[n_pads:]
        out = spring.outputs()
        rows.append((z * 1e3, out["Fz"], int((gap < 0).sum()), 1e3 * min(0.0, gap.min(initial=0.0)),
                     out["stress_max"] / 1e6))
    return rows


def step_cost(spring) -> dict:
    """Wall time per 1 ms step (ms) and the mean sub-steps of a 5 Hz ±3 mm cycle about 40 mm."""
    spring.reset()
    spring.preload(0.04)
    t, z = rig.sine_excitation(0.04, 3e-3, 5.0, 1, 200)
    start = time.perf_counter()
    r = spring.dynamic(t, z)
    return {"ms_per_1ms_step": 1e3 * (time.perf_counter() - start) / (len(t) - 1),
            "substeps_mean": float(np.mean(r.substeps[1:])),
            "peak_von_mises_MPa": float(r.stress_max.max() / 1e6)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacing-mm", type=float, default=100.0)
    parser.add_argument("--designs", default="multileaf-8,taper-4leaf")
    args = parser.parse_args(argv)
    cache = tempfile.mkdtemp(prefix="stations-")
    for name in args.designs.split(","):
        runs = {}
        for label, spacing in (("pads", None), ("stations", args.spacing_mm * 1e-3)):
            spring = LeafSpring(name, fidelity="modal", quasi_static=True, cache_dir=cache,
                                station_spacing=spacing)
            structure = spring.structure
            runs[label] = {"contacts": structure.n_contacts, "unknowns": structure.dofs.n_unknown,
                           "half_body_coordinates": int(structure.halves.K.shape[1]),
                           "band_half_width": int(structure.asm.kl),
                           "quasi_static": quasi_static(spring)}
            dynamic = LeafSpring(name, fidelity="modal", cache_dir=cache, station_spacing=spacing,
                                 step_control=StepControl.fmu())
            runs[label]["dynamic"] = step_cost(dynamic)
        rows = [{"z_mm": round(p[0], 1), "Fz_pads_N": round(p[1], 1), "Fz_stations_N": round(s[1], 1),
                 "ratio_percent": round(100 * (s[1] / p[1] - 1), 2) if abs(p[1]) > 1e-6 else None,
                 "stations_closed": s[2], "deepest_station_mm": round(s[3], 3),
                 "stress_max_pads_MPa": round(p[4], 1), "stress_max_stations_MPa": round(s[4], 1)}
                for p, s in zip(runs["pads"].pop("quasi_static"), runs["stations"].pop("quasi_static"))]
        print(json.dumps({"design": name, "spacing_mm": args.spacing_mm, **runs,
                          "quasi_static": rows}, indent=1), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
