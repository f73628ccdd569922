"""python -m dapcf.bench mpc [--vs acados] [--solvers rti,ipopt] [--json]

Times the MDNMPC back ends on the same closed-loop problems (a 1 m step, hover recovery from a
30° tilt with body rates, a 1 m/s circle segment) flown with DAPCF's simulator: true state fed
back, sensors off, MPC at 100 Hz, u_0 held on the thrust-lag plant. Each problem runs in C++
(``run_mpc_closed_loop``); solve times are the back ends' own steady-clock measurements.

With ``--vs acados`` the same OCP (17 states, N = 20, dt = 50 ms, the Table II weights on the
same residual y, the same input box and soft yaw-rate bound, the same references from the same
flatness code) is built with acados from the PyPI package comma-deps-acados (SQP_RTI,
GAUSS_NEWTON, PARTIAL_CONDENSING_HPIPM, ERK with 4 stages) and flown in this process on the
same simulator; its time is acados' own ``time_tot``. Generated code goes to a temporary
directory (or ``--acados-dir``), never into the source tree.

JSON: per solver ``median_ms``, ``p99_ms``, ``max_ms``, ``closed_loop_cost`` (Σ over the
problems of ∫ stage cost dt of the flown trajectory), ``fails`` (samples whose status was not
ok), per-problem details; and ``ratio_rti_over_acados`` (median over median) and
``cost_ratio_rti_over_acados``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

from .. import _core

CONTROL_RATE_HZ = 100.0


def _stats(times_ms: np.ndarray) -> dict:
    t = np.asarray(times_ms, dtype=float)
    return {
        "median_ms": float(np.median(t)),
        "p99_ms": float(np.percentile(t, 99)),
        "max_ms": float(np.max(t)),
        "samples": int(t.size),
    }


def run_dapcf(solver: str, vehicle, params) -> dict:
    p = _core.MdnmpcParams()
    p.mpc = params
    p.solver = solver
    times, cost, fails, per = [], 0.0, 0, {}
    for name in _core.mpc_scenario_names():
        d = _core.run_mpc_closed_loop(name, p, vehicle, CONTROL_RATE_HZ)
        times.append(np.asarray(d["solve_ms"]))
        cost += d["closed_loop_cost"]
        fails += int(d["fails"])
        per[name] = {
            "closed_loop_cost": d["closed_loop_cost"],
            "fails": int(d["fails"]),
            "rmse_m": d["rmse_m"],
            "median_ms": float(np.median(d["solve_ms"])),
            "bounds_ok": bool(d["bounds_ok"]),
        }
    out = _stats(np.concatenate(times))
    out.update({"closed_loop_cost": cost, "fails": fails, "problems": per})
    return out


# ----------------------------------------------------------------------------------------
# acados: the same OCP


def _acados_env(workdir: str) -> None:
    """Point acados_template at the wheel's install tree.

    The template expects an acados source checkout (ACADOS_SOURCE_DIR with include/, lib/,
    bin/t_renderer and interfaces/acados_template/acados_template/); the wheel ships the same
    pieces in other places, so a tree of symbolic links inside the work directory joins them.
    """
    import acados  # the comma-deps-acados wheel: libs, headers and the tera renderer

    root = os.path.join(workdir, "acados_root")
    tmpl = os.path.join(root, "interfaces", "acados_template")
    os.makedirs(tmpl, exist_ok=True)
    for name in ("include", "lib", "bin", "cmake"):
        link = os.path.join(root, name)
        if not os.path.lexists(link) and os.path.exists(os.path.join(acados.DIR, name)):
            os.symlink(os.path.join(acados.DIR, name), link)
    link = os.path.join(tmpl, "acados_template")
    if not os.path.lexists(link):
        os.symlink(acados.TEMPLATE_DIR, link)
    os.environ["ACADOS_SOURCE_DIR"] = root
    # The loader reads LD_LIBRARY_PATH only at process start; load acados' own libraries
    # globally now so the generated solver library resolves them.
    import ctypes

    for name in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1", "libacados.so"):
        path = os.path.join(acados.LIB_DIR, name)
        if os.path.exists(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)


def build_acados(vehicle, params, workdir: str):
    """The MDNMPC OCP in acados. Returns the AcadosOcpSolver."""
    _acados_env(workdir)
    import casadi as ca
    from acados.acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

    m = vehicle.mass_kg
    J = np.asarray(vehicle.inertia_kg_m2)
    Gam = np.diag(np.asarray(vehicle.rotor_drag_kg_s))
    sigma = vehicle.motor_time_constant_s
    Mtau = np.asarray(_core.Allocation(vehicle).matrix)[1:, :]
    g = np.array([0.0, 0.0, -vehicle.gravity_m_s2])

    x = ca.SX.sym("x", 17)
    u = ca.SX.sym("u", 4)
    par = ca.SX.sym("par", 10)  # f_ext_W (3), tau_ext_B (3), q_ref (4)
    pos, q, v, w, t = x[0:3], x[3:7], x[7:10], x[10:13], x[13:17]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    # Same rotation polynomial as core/quaternion.hpp (I + 2w[u]x + 2[u]x^2).
    R = ca.vertcat(
        ca.horzcat(1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        ca.horzcat(2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        ca.horzcat(2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )

    def lmat(a):
        return ca.vertcat(
            ca.horzcat(a[0], -a[1], -a[2], -a[3]),
            ca.horzcat(a[1], a[0], -a[3], a[2]),
            ca.horzcat(a[2], a[3], a[0], -a[1]),
            ca.horzcat(a[3], -a[2], a[1], a[0]),
        )

    T = ca.sum1(t)
    tau = ca.mtimes(Mtau, t)
    f_ext, tau_ext, q_ref = par[0:3], par[3:6], par[6:10]
    qdot = 0.5 * ca.mtimes(lmat(q), ca.vertcat(0, w))
    vdot = (T * R[:, 2] - ca.mtimes(R, ca.mtimes(Gam, ca.mtimes(R.T, v))) + f_ext) / m + g
    wdot = (tau - ca.cross(w, J * w) + tau_ext) / J
    tdot = (u - t) / sigma
    f_expl = ca.vertcat(v, qdot, vdot, wdot, tdot)

    model = AcadosModel()
    model.name = "dapcf_mdnmpc"
    model.x = x
    model.u = u
    model.p = par
    model.xdot = ca.SX.sym("xdot", 17)
    model.f_expl_expr = f_expl
    model.f_impl_expr = model.xdot - f_expl
    # Cost residual of mdnmpc_problem.hpp: q_e = q_ref ⊗ q* (hemisphere w ≥ 0 near the optimum).
    qe = ca.mtimes(lmat(q_ref), ca.vertcat(q[0], -q[1], -q[2], -q[3]))
    y_state = ca.vertcat(pos, qe, v, w, t)
    model.cost_y_expr = ca.vertcat(y_state, u)
    model.cost_y_expr_e = y_state

    ocp = AcadosOcp()
    ocp.model = model
    N = params.horizon_steps
    ocp.dims.N = N
    ocp.parameter_values = np.zeros(10)
    Q = np.concatenate([params.q_position, params.q_attitude, params.q_velocity, params.q_rate, params.q_thrust])
    # acados minimises ½‖y − y_ref‖²_W; W = 2Q reproduces yᵀQy.
    ocp.cost.cost_type = "NONLINEAR_LS"
    ocp.cost.cost_type_e = "NONLINEAR_LS"
    ocp.cost.W = 2.0 * np.diag(np.concatenate([Q, params.q_input]))
    ocp.cost.W_e = 2.0 * np.diag(Q)
    ocp.cost.yref = np.zeros(21)
    ocp.cost.yref_e = np.zeros(17)
    ocp.constraints.lbu = np.full(4, vehicle.rotor_thrust_min_N)
    ocp.constraints.ubu = np.full(4, vehicle.rotor_thrust_max_N)
    ocp.constraints.idxbu = np.arange(4)
    ocp.constraints.x0 = np.zeros(17)
    # Soft yaw-rate bound with the quadratic slack weight of yaw_rate_penalty (½ Z s² = w s²).
    r = vehicle.yaw_rate_max_rad_s
    for suffix in ("", "_e"):
        setattr(ocp.constraints, "idxbx" + suffix, np.array([12]))
        setattr(ocp.constraints, "lbx" + suffix, np.array([-r]))
        setattr(ocp.constraints, "ubx" + suffix, np.array([r]))
        setattr(ocp.constraints, "idxsbx" + suffix, np.array([0]))
        setattr(ocp.cost, "zl" + suffix, np.zeros(1))
        setattr(ocp.cost, "zu" + suffix, np.zeros(1))
        setattr(ocp.cost, "Zl" + suffix, np.full(1, 2.0 * params.yaw_rate_penalty))
        setattr(ocp.cost, "Zu" + suffix, np.full(1, 2.0 * params.yaw_rate_penalty))
    so = ocp.solver_options
    so.tf = N * params.dt_s
    so.nlp_solver_type = "SQP_RTI"
    so.hessian_approx = "GAUSS_NEWTON"
    so.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    so.integrator_type = "ERK"
    so.sim_method_num_stages = 4
    so.sim_method_num_steps = params.rk4_substeps
    so.print_level = 0
    ocp.code_export_directory = os.path.join(workdir, "c_generated_code")
    cwd = os.getcwd()
    os.chdir(workdir)  # acados writes its Makefile products relative to the working directory
    try:
        solver = AcadosOcpSolver(ocp, json_file=os.path.join(workdir, "acados_ocp.json"), verbose=False)
    finally:
        os.chdir(cwd)
    return solver


def run_acados(vehicle, params, workdir: str) -> dict:
    solver = build_acados(vehicle, params, workdir)
    N = params.horizon_steps
    sp = _core.SimulatorParams()
    sp.sensors_enabled = False
    steps_per_sample = int(round(1.0 / (CONTROL_RATE_HZ * (1.0 / sp.physics_rate_hz))))
    Tc = steps_per_sample / sp.physics_rate_hz
    refgen = _core.Mdnmpc(vehicle, _core.MdnmpcParams())  # reference and cost only
    lo, hi = vehicle.rotor_thrust_min_N, vehicle.rotor_thrust_max_N
    times, cost, fails, per = [], 0.0, 0, {}
    for name in _core.mpc_scenario_names():
        traj, initial, duration = _core.mpc_scenario(name, vehicle)
        sim = _core.Simulator(vehicle, sp)
        sim.reset(initial, 0)
        x0 = np.asarray(initial.to_vector())
        for k in range(N + 1):
            solver.set(k, "x", x0)
        for k in range(N):
            solver.set(k, "u", np.full(4, vehicle.hover_thrust_per_rotor_N()))
        t_ms, c, f, se = [], 0.0, 0, 0.0
        samples = int(np.floor(duration / Tc + 1e-9))
        for _ in range(samples):
            t = sim.time
            x = np.asarray(sim.state.to_vector())
            xs, us = refgen.build_reference(t, traj)
            solver.set(0, "lbx", x)
            solver.set(0, "ubx", x)
            for k in range(N + 1):
                par = np.concatenate([np.zeros(6), xs[k, 3:7]])
                solver.set(k, "p", par)
                y_state = np.concatenate([xs[k, 0:3], [1.0, 0.0, 0.0, 0.0], xs[k, 7:17]])
                solver.set(k, "yref", np.concatenate([y_state, us[k]]) if k < N else y_state)
            status = solver.solve()
            t_ms.append(1e3 * float(np.atleast_1d(solver.get_stats("time_tot"))[0]))
            u0 = np.asarray(solver.get(0, "u"))
            if status != 0 or not np.all(np.isfinite(u0)):
                f += 1
                u0 = np.full(4, vehicle.hover_thrust_per_rotor_N())
            u0 = np.clip(u0, lo, hi)
            c += Tc * refgen.stage_cost(x, xs[0], u0, us[0])
            se += float(np.sum((x[0:3] - xs[0, 0:3]) ** 2))
            sim.set_rotor_command(u0)
            for _ in range(steps_per_sample):
                sim.step()
        times.append(np.asarray(t_ms))
        cost += c
        fails += f
        per[name] = {"closed_loop_cost": c, "fails": f, "rmse_m": float(np.sqrt(se / samples)),
                     "median_ms": float(np.median(t_ms))}
    out = _stats(np.concatenate(times))
    out.update({"closed_loop_cost": cost, "fails": fails, "problems": per})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench mpc", description=__doc__.split("\n\n")[1])
    ap.add_argument("--vs", choices=["acados"], help="also run the peer solver on the same problems")
    ap.add_argument("--solvers", default="rti,ipopt", help="DAPCF back ends to time (comma list)")
    ap.add_argument("--ipopt-wall-time", type=float, default=None,
                    help="override ipopt_max_wall_time_s [s] (default: MpcParams default)")
    ap.add_argument("--acados-dir", default=None, help="directory for acados' generated code (default: a temp dir)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    solvers = [s for s in args.solvers.split(",") if s]
    for s in solvers:
        if s not in _core.mpc_solver_names():
            print(f"dapcf.bench mpc: unknown solver '{s}'", file=sys.stderr)
            return 2
    vehicle = _core.VehicleParams()
    params = _core.MpcParams()
    if args.ipopt_wall_time is not None:
        params.ipopt_max_wall_time_s = args.ipopt_wall_time
    params.validate()

    result: dict = {"control_rate_hz": CONTROL_RATE_HZ, "problems": list(_core.mpc_scenario_names()), "solvers": {}}
    for s in solvers:
        result["solvers"][s] = run_dapcf(s, vehicle, params)
    if args.vs == "acados":
        try:
            if args.acados_dir:
                os.makedirs(args.acados_dir, exist_ok=True)
                result["solvers"]["acados"] = run_acados(vehicle, params, os.path.abspath(args.acados_dir))
            else:
                with tempfile.TemporaryDirectory(prefix="dapcf_acados_") as d:
                    result["solvers"]["acados"] = run_acados(vehicle, params, d)
        except Exception as e:  # report why, do not fake a number
            result["acados_error"] = f"{type(e).__name__}: {e}"
        if "acados" in result["solvers"] and "rti" in result["solvers"]:
            a, r = result["solvers"]["acados"], result["solvers"]["rti"]
            result["ratio_rti_over_acados"] = r["median_ms"] / a["median_ms"]
            result["cost_ratio_rti_over_acados"] = r["closed_loop_cost"] / a["closed_loop_cost"]

    if args.json:
        print(json.dumps(result))
    else:
        print(f"MDNMPC closed loop at {CONTROL_RATE_HZ:.0f} Hz on: {', '.join(result['problems'])}")
        for s, r in result["solvers"].items():
            print(f"  {s:7s} median {r['median_ms']:8.3f} ms  p99 {r['p99_ms']:8.3f} ms  max {r['max_ms']:8.3f} ms  "
                  f"cost {r['closed_loop_cost']:10.4f}  fails {r['fails']}")
        if "ratio_rti_over_acados" in result:
            print(f"  rti/acados median time ratio {result['ratio_rti_over_acados']:.3f}, "
                  f"cost ratio {result['cost_ratio_rti_over_acados']:.4f}")
        if "acados_error" in result:
            print(f"  acados failed: {result['acados_error']}")
    return 0 if "acados_error" not in result else 1


if __name__ == "__main__":
    sys.exit(main())
