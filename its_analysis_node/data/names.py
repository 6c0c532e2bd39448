"""What a recording's data is named by (light: the command line's parser reads it)."""

FORCE_KINDS = ("membrane", "bending", "total")
# its plot WHAT: (axis label, scale) of the per-frame figures, axis label of the per-vertex ones
PER_FRAME = {
    "time_step": ("time step [ms]", 1e3),
    "requested_time_step": ("requested time step [ms]", 1e3),
    "cg_iterations": ("CG iterations of the last solve", 1.0),
    "cg_residual": ("CG relative residual", 1.0),
    "step_count": ("integrator steps per frame", 1.0),
    "rejected_step_count": ("rejected steps per frame", 1.0),
    "kinetic_energy": ("kinetic energy [J]", 1.0),
    "contact_count": ("vertices in contact", 1.0),
}
PER_VERTEX = {
    **{f"{kind}_force": f"{kind} force on vertex {{v}} [N]" for kind in FORCE_KINDS},
    "height": "height (z) of vertex {v} [m]",
    "speed": "speed of vertex {v} [m/s]",
}
PLOTTED = (*PER_FRAME, *PER_VERTEX)
