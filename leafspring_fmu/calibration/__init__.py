"""Calibration of a spring to a measured rig test (docs/calibration.md).

- ``record``: the test file (CSV in mm, N, s), checked row by row; turning points, cycles;
- ``physical``: the friction parameters of the model fitted along the measured path;
- ``fancher``: the Fancher envelope model and its fit;
- ``statistics``: uncertainty and identifiability from the Jacobian;
- ``design_file``: the calibrated design written as a design file;
- ``calibrate``: all of it for one test, with the loop metrics measured vs model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .record import RecordError, RigRecord, read_record

MM = 1e-3

__all__ = ["RecordError", "RigRecord", "read_record", "Calibration", "calibrate", "loop_table"]


@dataclass(frozen=True)
class Calibration:
    """A calibrated test: the physical fit, the envelope fit and the per-amplitude loops."""
    record: RigRecord
    physical: object           # physical.PhysicalFit
    fancher: object            # fancher.FancherFit
    loops: list                # dicts of report units, one per amplitude (``loop_table``)

    def report(self) -> dict:
        return {"record": self.record.source, "rows": self.record.n,
                "median_rate_mm_per_s": None if self.record.rate() is None else self.record.rate() / MM,
                "physical": self.physical.report(), "fancher": self.fancher.report(),
                "loops": self.loops}


def loop_table(record: RigRecord, model_force, envelope_force, offset: float = 0.0,
               tolerance=None) -> list[dict]:
    """Loop area and dynamic rate of the last closed cycle of each amplitude: measured,
    model (at the measured deflection + ``offset`` m), envelope model."""
    from .. import rig
    from .record import REVERSAL_TOLERANCE, closed_cycles
    rows = []
    for cy in closed_cycles(record.z, REVERSAL_TOLERANCE if tolerance is None else tolerance):
        sl = slice(cy.start, cy.stop + 1)
        entry = {"amplitude_mm": cy.amplitude / MM, "mean_deflection_mm": cy.mean_deflection / MM,
                 "rows": [cy.start + 1, cy.stop + 1]}
        for key, z, F in (("measured", record.z, record.F), ("model", record.z + offset, model_force),
                          ("fancher", record.z, envelope_force)):
            zz, FF = np.asarray(z)[sl], np.asarray(F)[sl]
            entry[key] = {"loop_area_J": rig.loop_area(zz, FF), "dynamic_rate_N_per_mm": rig.dynamic_rate(zz, FF) * MM}
        for key in ("model", "fancher"):
            for metric, error in (("loop_area_J", "loop_area_error_percent"),
                                  ("dynamic_rate_N_per_mm", "dynamic_rate_error_percent")):
                measured = entry["measured"][metric]
                entry[key][error] = (100.0 * (entry[key][metric] / measured - 1.0)
                                     if measured != 0.0 else None)
        rows.append(entry)
    return rows


def calibrate(design, record: RigRecord, parameters=None, increment: float = 0.5e-3,
              tolerance=None, max_evaluations: int = 30, progress: bool = False) -> Calibration:
    """Fit the physical model (``parameters``, default the four friction coefficients)
    and the Fancher envelope model to ``record``; the loops measured vs both."""
    from . import fancher, physical
    from .record import REVERSAL_TOLERANCE
    tol = REVERSAL_TOLERANCE if tolerance is None else tolerance
    fit = physical.fit_physical(design, record, parameters or physical.DEFAULT_PARAMETERS,
                                increment=increment, tolerance=tol, max_evaluations=max_evaluations,
                                progress=progress)
    env = fancher.fit_fancher(record.z, record.F, tol)
    offset = fit.values["deflection_offset_mm"] * MM
    return Calibration(record=record, physical=fit, fancher=env,
                       loops=loop_table(record, fit.force, env.force, offset, tol))
