"""Validation cases: run a bundled scene in-process, measure, and compare with its reference.

Each case returns a dict of measured quantities, reference values and errors; the tests assert on
them and `docs/make_validation.py` turns them into docs/validation.md with figures. One module per
family of cases; every name is importable from here (`from taichi_mps import validation as V`).
"""
from .common import (REFERENCE, SCENES, body_front, completed, json_load, read_probes, run,
    snapshots)
from .fluids import (HYDROSTATIC_SAMPLING, HYDROSTATIC_WINDOW, column_surface,
    compare_martin_moyce, dam_break, hydrostatic, interface_height, layered_poiseuille,
    load_martin_moyce, poiseuille, settled_pressure, stratified)
from .bingham import (bingham_channel, bingham_profile, fit_plug)
from .incline import (INCLINE_WINDOW, bagnold_inertial_number, bagnold_velocity, granular_incline,
    incline_profile, inertial_friction, profile_exponent)
from .collapse import (COLLAPSE_COARSE, COLLAPSE_END, COLLAPSE_FINE, granular_collapse,
    lube_runout, settling_times)
from .heaps import (REPOSE_SHIFTS, column_profile, contiguous_body, flank_angles, heap_measure,
    profile_flanks, profile_shape_exponents, repose, repose_runs, repose_summary, slope_slump)
from .bed import nearest_start_distance, sand_bed_at_rest
from .hopper import (HOPPER_LIQUID, HOPPER_LIQUID_RESOLVED, LIQUID_FIT_END, beverloo_fit,
    discharge_quarters, hopper_discharge, hopper_level, hopper_sound_speed)
