"""One peer run of the benchmark sheet, inside the peers' own environment (no ITS imports).

Input (npz): rest (n, 3), start (n, 3) positions [m], masses (n,) [kg], triangles (m, 3),
pinned (k,), and the scalars young [Pa], thickness [m], bending_d [N m], gravity [m/s^2].
Runs `duration` simulated seconds at step `dt` (with `substeps` solver steps per step where a
solver needs them) and writes the final positions in the input's vertex order, the samples at
every `sample` seconds, and the wall time of the stepping alone as JSON next to them.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def mujoco_run(scene, dt, duration, sample):
    import mujoco

    rest, triangles, pinned = scene["rest"], scene["triangles"], scene["pinned"]
    points = " ".join(f"{c:.17g}" for c in rest.ravel())
    elements = " ".join(str(int(i)) for i in triangles.ravel())
    young, thickness = float(scene["young"]), float(scene["thickness"])
    xml = f"""<mujoco>
  <option timestep="{dt}" integrator="discrete" gravity="0 0 {-float(scene["gravity"])}"/>
  <worldbody>
    <flexcomp name="sheet" type="direct" point="{points}" element="{elements}" dim="2"
              radius="0.001" mass="{float(scene["masses"].sum())}">
      <edge equality="false"/>
      <elasticity young="{young}" poisson="0" thickness="{thickness}" elastic2d="both"/>
      <contact contype="0" conaffinity="0" selfcollide="none"/>
      <pin id="{" ".join(str(int(p)) for p in pinned)}"/>
    </flexcomp>
  </worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    bodies = model.flex_vertbodyid
    for vertex, body in enumerate(bodies):  # the area-lumped masses of the common scene
        if body > 0:
            model.body_mass[body] = scene["masses"][vertex]
    mujoco.mj_setConst(model, data)
    for vertex, body in enumerate(bodies):
        if body > 0:
            address = model.jnt_qposadr[model.body_jntadr[body]]
            data.qpos[address : address + 3] = scene["start"][vertex] - rest[vertex]
    mujoco.mj_forward(model, data)
    return _loop(
        lambda: mujoco.mj_step(model, data), lambda: data.flexvert_xpos.copy(), dt, duration, sample
    )


def newton_run(scene, dt, duration, sample, solver_name, substeps, iterations):
    wp = _warp()
    import newton

    rest, start = scene["rest"], scene["start"]
    builder = newton.ModelBuilder(gravity=(0.0, 0.0, -float(scene["gravity"])))
    young, thickness = float(scene["young"]), float(scene["thickness"])
    membrane = young * thickness  # E t [N/m], nu = 0: mu = E t / 2, lambda = 0
    area_density = _area_density(scene)
    h = float(
        np.median(
            np.linalg.norm(rest[scene["triangles"][:, 0]] - rest[scene["triangles"][:, 1]], axis=1)
        )
    )
    builder.add_cloth_mesh(
        pos=wp.vec3(0.0, 0.0, 0.0),
        rot=wp.quat_identity(),
        scale=1.0,
        vel=wp.vec3(0.0, 0.0, 0.0),
        vertices=[wp.vec3(*p) for p in start],
        indices=[int(i) for i in scene["triangles"].ravel()],
        density=area_density,
        # mu t and lambda t of the same linear membrane (nu = 0: lambda = 0). The semi-implicit
        # solver's triangles are the stable Neo-Hookean with the raw lambda, whose small-strain
        # Lame constant is lambda - mu, so it is given lambda + mu (and with 0 it drops the area
        # term: mu |F|^2 alone pulls every triangle to a point); VBD adds mu to what it is given.
        tri_ke=membrane / 2.0,
        tri_ka=membrane / 2.0 if solver_name == "semi_implicit" else 0.0,
        tri_kd=0.0,
        edge_ke=float(scene["bending_d"]) / h**3,  # small-angle match to D on right-triangle cells
        edge_kd=0.0,
        add_springs=solver_name == "xpbd",
        spring_ke=membrane * 0.67,
        spring_kd=0.0,
        particle_radius=1e-3,
    )
    for p in scene["pinned"]:
        builder.particle_mass[int(p)] = 0.0
        builder.particle_flags[int(p)] = builder.particle_flags[int(p)] & ~1  # not active
    if solver_name == "vbd":
        builder.color(include_bending=True)
    model = builder.finalize(device="cpu")
    # No self-contact, as in the model every engine is compared on (ours has none): Newton
    # builds a particle hash grid for particle-particle contact wherever particles have a
    # radius (rebuilt every solver step), and its semi-implicit solver tests every particle
    # against every triangle by default; at 21 x 21 the two took 96 % of a step.
    model.particle_grid = None
    model.particle_max_radius = 0.0  # what XPBD's particle-particle contact is keyed on
    # the rest shape is the flat sheet even when the start is tilted
    if solver_name == "semi_implicit":
        solver = newton.solvers.SolverSemiImplicit(model=model, enable_tri_contact=False)
    elif solver_name == "vbd":
        solver = newton.solvers.SolverVBD(model=model, iterations=iterations)
    else:
        solver = newton.solvers.SolverXPBD(model=model, iterations=iterations)
    return _newton_loop(model, solver, dt, substeps, duration, sample)


def style3d_run(scene, dt, duration, sample, substeps, iterations):
    """Newton's Style3D cloth solver (projective dynamics with PCG) on the scene: Baraff and
    Witkin's stretch energy with weft, warp and shear stiffness A (ku (|Fu| - 1)^2 + kv (|Fv| -
    1)^2 + ks (Fu . Fv)^2) / 2, which for small strains is the linear membrane of E t with
    nu = 0 at ku = kv = E t and ks = E t / 2 (Fu . Fv is twice the shear strain); Bergou et al.'s
    quadratic bending (k / 2) x^T Q x, Q approximating the squared Laplacian, at k = D. The
    rest shape is the flat sheet (its panel coordinates: rest x, y). `iterations`: its
    non-linear iterations a step (each with its default 10 PCG iterations)."""
    wp = _warp()
    import newton
    from newton.solvers import style3d

    rest, start = scene["rest"], scene["start"]
    membrane = float(scene["young"]) * float(scene["thickness"])
    bending = float(scene["bending_d"])
    builder = newton.ModelBuilder(gravity=(0.0, 0.0, -float(scene["gravity"])))
    newton.solvers.SolverStyle3D.register_custom_attributes(builder)
    style3d.add_cloth_mesh(
        builder,
        pos=wp.vec3(0.0, 0.0, 0.0),
        rot=wp.quat_identity(),
        vel=wp.vec3(0.0, 0.0, 0.0),
        vertices=[wp.vec3(*p) for p in start],
        indices=[int(i) for i in scene["triangles"].ravel()],
        panel_verts=[wp.vec2(*p) for p in rest[:, :2]],
        density=_area_density(scene),
        tri_aniso_ke=wp.vec3(membrane, membrane, membrane / 2.0),
        edge_aniso_ke=wp.vec3(bending, bending, bending),
        tri_ka=0.0,
        tri_kd=0.0,
        edge_kd=0.0,
        particle_radius=1e-3,
    )
    for vertex, mass in enumerate(scene["masses"]):  # the area-lumped masses of the scene
        builder.particle_mass[vertex] = float(mass)
    for p in scene["pinned"]:
        builder.particle_mass[int(p)] = 0.0
        builder.particle_flags[int(p)] = builder.particle_flags[int(p)] & ~1  # not active
    model = builder.finalize(device="cpu")
    solver = newton.solvers.SolverStyle3D(
        model=model, config=newton.solvers.SolverStyle3D.Config(iterations=iterations)
    )
    solver.collision = None  # no self-contact, as in the model every engine is compared on
    return _newton_loop(model, solver, dt, substeps, duration, sample)


def _newton_loop(model, solver, dt, substeps, duration, sample):
    """_loop over a Newton solver's steps, `substeps` of them a step of dt."""
    states = [model.state(), model.state()]
    control = model.control()
    sub = dt / substeps

    def step():
        for _ in range(substeps):
            states[0].clear_forces()
            solver.step(states[0], states[1], control, None, sub)
            states[0], states[1] = states[1], states[0]

    return _loop(step, lambda: states[0].particle_q.numpy().astype(float), dt, duration, sample)


def _warp():
    """Warp, started quietly (its kernels on the CPU)."""
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return wp


def _area_density(scene) -> float:
    """[kg/m^2] the sheet's mass over its rest area."""
    return float(scene["masses"].sum()) / _area(scene["rest"], scene["triangles"])


def _area(x, t):
    return float(
        0.5
        * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1).sum()
    )


def _loop(step, positions, dt, duration, sample):
    """Samples at t = 0 and every `sample` seconds (or at the end); the wall time of the steps
    after the first (which includes any just-in-time compilation), scaled to all of them."""
    steps = round(duration / dt)
    every = max(1, round(sample / dt)) if sample > 0 else steps
    samples = [positions()]
    step()
    if every == 1:
        samples.append(positions())
    wall = 0.0
    for k in range(2, steps + 1):
        t0 = time.perf_counter()
        step()
        wall += time.perf_counter() - t0
        if k % every == 0:
            samples.append(positions())
    return np.stack(samples), wall * steps / max(steps - 1, 1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("scene")
    parser.add_argument("out")
    parser.add_argument(
        "--engine", required=True, choices=["mujoco", "semi_implicit", "vbd", "xpbd", "style3d"]
    )
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--sample", type=float, default=0.0)
    parser.add_argument("--substeps", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=10)
    args = parser.parse_args()
    scene = dict(np.load(args.scene))
    if args.engine == "mujoco":
        samples, wall = mujoco_run(scene, args.dt, args.duration, args.sample)
    elif args.engine == "style3d":
        samples, wall = style3d_run(
            scene, args.dt, args.duration, args.sample, args.substeps, args.iterations
        )
    else:
        samples, wall = newton_run(
            scene, args.dt, args.duration, args.sample, args.engine, args.substeps, args.iterations
        )
    np.save(args.out, samples)
    with open(args.out + ".json", "w") as f:
        json.dump(
            {"wall": wall, "duration": args.duration, "finite": bool(np.isfinite(samples).all())}, f
        )


if __name__ == "__main__":
    main()
