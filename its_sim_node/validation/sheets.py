"""The benchmark sheet: the contact-free swinging sheet of the performance and accuracy
benchmarks and of the accuracy tests."""

from its_sim_node.physics import Material, Settings, Simulation, generators

# Material as the peers are set up: membrane E*t = 1e4 N/m, about 6.7e3 N/m per edge spring;
# plate bending D = 8.3e-4 N m, k_b = D/6 for Discrete Shells (docs/physics.md).
MEMBRANE_STIFFNESS = 6.7e3  # [N/m]
PLATE_BENDING = 8.3e-4  # D [N m]


def swinging_sheet(
    n: int,
    *,
    time_step: float = 1e-3,
    integrator: str = "implicit",
    adaptive: bool = False,
    bending: bool = True,
    cg_tolerance: float = Settings.cg_tolerance,
    experiments: int = 1,
    preconditioner: str = Settings.preconditioner,
) -> Simulation:
    """A 1 m x 1 m sheet, n x n vertices, horizontal at rest, corners 0 and n-1 pinned, 1 kg,
    g = 9.81 m/s^2 along -z, no damping."""
    material = Material(
        membrane_stiffness=MEMBRANE_STIFFNESS,
        membrane_damping=0.0,
        bending_stiffness=PLATE_BENDING / 6.0 if bending else 0.0,
        bending_damping=0.0,
        bending_model="discrete_shells",
    )
    settings = Settings(
        gravity=(0.0, 0.0, -9.81),
        time_step=time_step,
        total_mass=1.0,
        integrator=integrator,
        adaptive=adaptive,
        cg_tolerance=cg_tolerance,
        preconditioner=preconditioner,
        min_time_step=min(1e-6, time_step),
    )
    sim = Simulation(
        generators.sheet(1.0, 1.0, columns=n),
        {f"e{i}": material for i in range(experiments)},
        settings,
    )
    sim.pin(0)
    sim.pin(n - 1)
    return sim
