"""Running a case: set-up (build: case -> particles -> Simulation), the output cadence
(output), checkpointing (cadence, signals, writing), the output directory and run record
(outdir), the cost estimate (estimate) and the run itself (loop)."""

from dsph.run.build import (
    InitialState,
    derived_numbers,
    fluid_phases,
    load_initial_state,
    load_restart,
    numerics,
    phase_properties,
    setup,
    tension_matrix,
)
from dsph.run.estimate import ResourceError, estimate_cost
from dsph.run.loop import FINAL_STOPS, OutputIOError, RunLimits, completed, run
from dsph.run.outdir import OutputError

__all__ = ["FINAL_STOPS", "InitialState", "OutputError", "OutputIOError", "ResourceError",
           "RunLimits", "completed", "derived_numbers", "estimate_cost", "fluid_phases",
           "load_initial_state", "load_restart", "numerics", "phase_properties", "run",
           "setup", "tension_matrix"]
