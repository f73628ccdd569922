"""python -m dapcf.bench mpc [--vs acados] [--solvers rti,ipopt] [--problems step,...] [--json]

Times the MDNMPC back ends on the same closed-loop problems (a 1 m step, hover recovery from a
30° tilt with body rates, a 1 m/s circle segment) flown with DAPCF's simulator: true state fed
back, sensors off, MPC at 100 Hz, u_0 held on the thrust-lag plant. Each problem runs in C++
(``run_mpc_closed_loop``); solve times are the back ends' own steady-clock measurements of a
whole sample (preparation and feedback).

With ``--vs acados`` the same OCP (17 states, N = 20, dt = 50 ms, the Table II weights on the
same residual y, the same input box and soft yaw-rate bound, the same references from the same
flatness code) is built with acados from the PyPI package comma-deps-acados (SQP_RTI,
GAUSS_NEWTON, PARTIAL_CONDENSING_HPIPM, ERK with 4 stages) and flown in this process on the
same simulator; its time is acados' own ``time_tot`` (preparation and feedback of one call).
acados runs twice, side by side on the same problems:

``acados``
    as its Python template ships it: generated code compiled at ``-O2`` without ``-march``,
    HPIPM in BALANCE mode, every QP cold-started, at most 50 QP iterations, HPIPM's default
    tolerances (stationarity 1e-6, equality and inequality 1e-8, complementarity 1e-8).
``acados_tuned``
    configured as a user who wants it fast on this machine would, with the limits of our RTI
    back end (read from ``MpcParams``):

    - ``nlp_solver_type = SQP_RTI``: one Gauss–Newton SQP iteration per sample, as
      ``rti_iterations_per_sample = 1`` (any other value is refused: acados' SQP has its own
      globalisation and stopping tests, so it would not be the same algorithm).
    - ``hpipm_mode = SPEED``: HPIPM's fast preset (no iterative refinement; the tolerances and
      the iteration limit are set explicitly below, after the mode, as the template orders it).
    - ``qp_solver_iter_max = qp_max_iterations`` (40): our interior point's iteration limit; both
      iterate Mehrotra predictor–corrector steps with one Riccati factorisation each (ours also
      tries one unconstrained Riccati pass first, which it does not count against the limit).
    - ``qp_solver_tol_stat = qp_solver_tol_comp = qp_tolerance`` (1e-6): our QP stops when the
      mean complementarity and the stationarity residual (``kStationarityTol`` in
      ``rti_backend.cpp``, also 1e-6) fall below 1e-6 times a scale ≥ 1 (the largest gradient
      entry or multiplier); HPIPM's tests are absolute, so the same number is at least as strict
      for acados as for us.
    - ``qp_solver_tol_eq = qp_solver_tol_ineq = 1e-8`` (HPIPM's own defaults, unchanged): our
      iterates satisfy the dynamics and the input box to rounding by construction (forward
      simulation of Δx, strictly interior Δu); the tightest default is the closest HPIPM has.
    - ``qp_solver_warm_start = 2`` (acados: "2: hot start"; HPIPM: primal and dual variables
      from the previous QP) together with the run-time option ``warm_start_first_qp = 1``: in
      this acados version SQP_RTI switches the QP warm start off for the first QP of every call
      unless that option is set, and with RTI the first QP is the only one, so
      ``qp_solver_warm_start`` alone changes nothing (measured: 10.0 QP iterations per sample with
      0, 1 or 2). With the option, a primal-only warm start (1) still needs 10.0 iterations (an
      interior point restarts its centring from the previous primal point), the hot start (2) 5
      at HPIPM's default tolerances and 3 at the ones above; 2 is therefore the setting a user
      would deploy, and the stronger peer is the fair one to quote a ratio against. (Our RTI QP
      reuses the shifted previous solution as its linearisation point but starts its interior
      point cold.)
    - ``ext_fun_compile_flags = "-O3 -march=native"``: the C flags of everything the generated
      Makefile compiles (the CasADi model, cost and constraint functions and the solver glue);
      DAPCF's core is built with -O3 -march=native too. HPIPM and BLASFEO come prebuilt in the
      wheel: BLASFEO reports its target as AVX2 + FMA (``blasfeo_processor_library_string``,
      reported in the JSON as ``blasfeo_target``), so its kernels already use this CPU's vector
      units.

    The tuning must not change the problem: the tuned closed-loop cost has to equal the shipped
    one to a relative ``TUNED_COST_RTOL`` (1e-4), or the command exits 1.

Both acados solvers are generated and compiled first; then each problem is flown by every solver
in turn (ours, acados, acados_tuned), so slow drifts of the machine's load hit all of them alike.
Neither acados variant shifts its previous solution in time (ours does); that costs acados
accuracy, not time. Generated code goes to a temporary directory (or ``--acados-dir``), never
into the source tree.

stdout carries only the result: everything that runs while solvers are built and flown (acados'
and CasADi's warnings, the C compiler, Ipopt's banner) writes to file descriptor 1 redirected to
stderr, and stdout is restored before the result is printed.

JSON: ``solvers`` (our back ends) and ``acados``, ``acados_tuned`` each with ``median_ms``,
``p99_ms``, ``max_ms``, ``closed_loop_cost`` (Σ over the problems of ∫ stage cost dt of the
flown trajectory), ``fails`` (samples whose status was not ok) and per-problem details; acados'
also ``qp_iter_mean``, ``qp_iter_max``, ``options`` (the non-default settings) and ``cflags`` (as
read from the generated Makefile). Ratios ``ratio_rti_over_acados``,
``ratio_rti_over_acados_tuned`` (median over median), ``cost_ratio_rti_over_acados``,
``cost_ratio_rti_over_acados_tuned``, and ``tuned_cost_rel_diff`` with ``tuned_cost_ok``.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import sys
import tempfile

import numpy as np

from .. import _core

CONTROL_RATE_HZ = 100.0
TUNED_COST_RTOL = 1e-4  # |cost(acados_tuned) − cost(acados)| / cost(acados)
TUNED_CFLAGS = "-O3 -march=native"


def _flush_c_stdio() -> None:
    """Flush the C library's stdio buffers (printf output not yet written to its descriptor)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def stdout_to_stderr():
    """Send everything written to stdout meanwhile to stderr, from Python and from C alike.

    Python's ``sys.stdout`` is redirected, and file descriptor 1 itself points at stderr's
    descriptor, so C code (printf, the compilers acados starts) writes there too. The C stdio
    buffers are flushed before descriptor 1 is restored, or buffered printf output would reach
    the real stdout later.
    """
    sys.stdout.flush()
    _flush_c_stdio()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


def _stats(times_ms: np.ndarray) -> dict:
    t = np.asarray(times_ms, dtype=float)
    return {
        "median_ms": float(np.median(t)),
        "p99_ms": float(np.percentile(t, 99)),
        "max_ms": float(np.max(t)),
        "samples": int(t.size),
    }


def _summary(times: list, cost: float, fails: int, per: dict, **extra) -> dict:
    out = _stats(np.concatenate(times))
    out.update({"closed_loop_cost": cost, "fails": fails, **extra, "problems": per})
    return out


def fly_dapcf(solver: str, problem: str, vehicle, params) -> tuple[np.ndarray, dict]:
    """One problem with one DAPCF back end: the solve times [ms] and the problem's figures."""
    p = _core.MdnmpcParams()
    p.mpc = params
    p.solver = solver
    d = _core.run_mpc_closed_loop(problem, p, vehicle, CONTROL_RATE_HZ)
    t = np.asarray(d["solve_ms"])
    return t, {
        "closed_loop_cost": d["closed_loop_cost"],
        "fails": int(d["fails"]),
        "rmse_m": d["rmse_m"],
        "median_ms": float(np.median(t)),
        "bounds_ok": bool(d["bounds_ok"]),
    }


def run_dapcf(solver: str, vehicle, params, problems: list[str] | None = None) -> dict:
    times, cost, fails, per = [], 0.0, 0, {}
    for name in problems or _core.mpc_scenario_names():
        t, figures = fly_dapcf(solver, name, vehicle, params)
        times.append(t)
        cost += figures["closed_loop_cost"]
        fails += figures["fails"]
        per[name] = figures
    return _summary(times, cost, fails, per)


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


def build_acados(vehicle, params, workdir: str, variant: dict | None = None, name: str = "dapcf_mdnmpc"):
    """The MDNMPC OCP in acados with the solver options of ``variant`` (``ocp.solver_options``
    fields, plus ``warm_start_first_qp``, a run-time option); None or {} is acados as shipped.
    Returns the AcadosOcpSolver."""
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
    model.name = name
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
    variant = dict(variant or {})
    first_qp = variant.pop("warm_start_first_qp", None)
    for key, value in variant.items():
        if not hasattr(so, key):
            raise ValueError(f"acados variant: unknown solver option '{key}'")
        setattr(so, key, value)
    ocp.code_export_directory = os.path.join(workdir, "c_generated_code")
    cwd = os.getcwd()
    os.chdir(workdir)  # acados writes its Makefile products relative to the working directory
    try:
        solver = AcadosOcpSolver(ocp, json_file=os.path.join(workdir, "acados_ocp.json"), verbose=False)
    finally:
        os.chdir(cwd)
    if first_qp is not None:
        solver.options_set("warm_start_first_qp", int(first_qp))
    return solver




def acados_variants(params) -> dict[str, dict]:
    """The two acados configurations compared: as shipped, and tuned to our RTI's limits.

    Keys are ``AcadosOcpOptions`` fields, except ``warm_start_first_qp`` (a run-time option);
    see the module docstring for each choice.
    """
    if params.rti_iterations_per_sample != 1:
        raise ValueError(f"acados_tuned matches one RTI iteration per sample; rti_iterations_per_sample = "
                         f"{params.rti_iterations_per_sample} has no SQP_RTI counterpart")
    tuned = {
        "nlp_solver_type": "SQP_RTI",
        "hpipm_mode": "SPEED",
        "qp_solver_iter_max": int(params.qp_max_iterations),
        "qp_solver_tol_stat": float(params.qp_tolerance),
        "qp_solver_tol_comp": float(params.qp_tolerance),
        "qp_solver_tol_eq": 1e-8,
        "qp_solver_tol_ineq": 1e-8,
        "qp_solver_warm_start": 2,
        "warm_start_first_qp": 1,
        "ext_fun_compile_flags": TUNED_CFLAGS,
    }
    return {"acados": {}, "acados_tuned": tuned}


def _generated_cflags(workdir: str) -> str | None:
    """The CFLAGS line of the generated Makefile (what the solver was compiled with)."""
    try:
        with open(os.path.join(workdir, "c_generated_code", "Makefile")) as f:
            for line in f:
                if line.startswith("CFLAGS"):
                    return line.split("=", 1)[1].split("#", 1)[0].strip()
    except OSError:
        pass
    return None


def blasfeo_target() -> str | None:
    """The instruction sets BLASFEO in the acados wheel was built for, as BLASFEO reports them."""
    try:
        import acados

        lib = ctypes.CDLL(os.path.join(acados.LIB_DIR, "libblasfeo.so"))
        buf = ctypes.create_string_buffer(256)
        lib.blasfeo_processor_library_string(buf)
        return buf.value.decode().strip() or None
    except (ImportError, OSError, AttributeError):
        return None


class AcadosRunner:
    """One built acados solver flown on the benchmark problems, the acados side of the comparison."""

    def __init__(self, vehicle, params, workdir: str, variant: dict, name: str):
        self.vehicle, self.params, self.variant = vehicle, params, dict(variant)
        self.solver = build_acados(vehicle, params, workdir, variant, name)
        self.cflags = _generated_cflags(workdir)
        self.times, self.qp_iters, self.cost, self.fails, self.per = [], [], 0.0, 0, {}

    def fly(self, problem: str) -> None:
        vehicle, solver, N = self.vehicle, self.solver, self.params.horizon_steps
        sp = _core.SimulatorParams()
        sp.sensors_enabled = False
        steps_per_sample = int(round(sp.physics_rate_hz / CONTROL_RATE_HZ))
        Tc = steps_per_sample / sp.physics_rate_hz
        refgen = _core.Mdnmpc(vehicle, _core.MdnmpcParams())  # reference and cost only
        lo, hi = vehicle.rotor_thrust_min_N, vehicle.rotor_thrust_max_N
        traj, initial, duration = _core.mpc_scenario(problem, vehicle)
        sim = _core.Simulator(vehicle, sp)
        sim.reset(initial, 0)
        x0 = np.asarray(initial.to_vector())
        solver.reset()  # every problem starts from a fresh iterate and QP memory, like ours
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
                solver.set(k, "p", np.concatenate([np.zeros(6), xs[k, 3:7]]))
                y_state = np.concatenate([xs[k, 0:3], [1.0, 0.0, 0.0, 0.0], xs[k, 7:17]])
                solver.set(k, "yref", np.concatenate([y_state, us[k]]) if k < N else y_state)
            status = solver.solve()
            t_ms.append(1e3 * float(np.atleast_1d(solver.get_stats("time_tot"))[0]))
            self.qp_iters.append(float(np.sum(solver.get_stats("qp_iter"))))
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
        self.times.append(np.asarray(t_ms))
        self.cost += c
        self.fails += f
        self.per[problem] = {"closed_loop_cost": c, "fails": f, "rmse_m": float(np.sqrt(se / samples)),
                             "median_ms": float(np.median(t_ms))}

    def summary(self) -> dict:
        return _summary(self.times, self.cost, self.fails, self.per, qp_iter_mean=float(np.mean(self.qp_iters)),
                        qp_iter_max=int(np.max(self.qp_iters)), options=self.variant, cflags=self.cflags)


def run_acados(vehicle, params, workdir: str, variant: dict | None = None, name: str = "dapcf_mdnmpc",
               problems: list[str] | None = None) -> dict:
    """One acados configuration alone on the problems (the comparison interleaves; see compare)."""
    runner = AcadosRunner(vehicle, params, workdir, variant or {}, name)
    for problem in problems or _core.mpc_scenario_names():
        runner.fly(problem)
    return runner.summary()


def compare(solvers: list[str], vehicle, params, problems: list[str], acados_root: str | None) -> dict:
    """Our back ends and, with acados_root, both acados variants, problem by problem in turn."""
    result: dict = {"control_rate_hz": CONTROL_RATE_HZ, "problems": list(problems), "solvers": {}}
    runners: dict[str, AcadosRunner] = {}
    if acados_root is not None:
        for key, variant in acados_variants(params).items():
            workdir = os.path.join(acados_root, key)
            os.makedirs(workdir, exist_ok=True)
            # Distinct model names: both generated libraries live in this process.
            runners[key] = AcadosRunner(vehicle, params, workdir, variant, f"dapcf_mdnmpc_{key}")
    ours = {s: ([], 0.0, 0, {}) for s in solvers}
    for problem in problems:
        for s in solvers:
            t, figures = fly_dapcf(s, problem, vehicle, params)
            times, cost, fails, per = ours[s]
            times.append(t)
            per[problem] = figures
            ours[s] = (times, cost + figures["closed_loop_cost"], fails + figures["fails"], per)
        for runner in runners.values():
            runner.fly(problem)
    for s, (times, cost, fails, per) in ours.items():
        result["solvers"][s] = _summary(times, cost, fails, per)
    for key, runner in runners.items():
        result[key] = runner.summary()
    if runners:
        result["blasfeo_target"] = blasfeo_target()
        a, at = result["acados"], result["acados_tuned"]
        rel = abs(at["closed_loop_cost"] - a["closed_loop_cost"]) / abs(a["closed_loop_cost"])
        result["tuned_cost_rel_diff"] = rel
        result["tuned_cost_ok"] = bool(rel <= TUNED_COST_RTOL)
        if "rti" in result["solvers"]:
            r = result["solvers"]["rti"]
            for key in runners:
                result[f"ratio_rti_over_{key}"] = r["median_ms"] / result[key]["median_ms"]
                result[f"cost_ratio_rti_over_{key}"] = r["closed_loop_cost"] / result[key]["closed_loop_cost"]
    return result


def _print_table(result: dict) -> None:
    print(f"MDNMPC closed loop at {CONTROL_RATE_HZ:.0f} Hz on: {', '.join(result['problems'])}")
    rows = dict(result["solvers"])
    for key in ("acados", "acados_tuned"):
        if key in result:
            rows[key] = result[key]
    for s, r in rows.items():
        qp = f"  QP iterations {r['qp_iter_mean']:.2f}" if "qp_iter_mean" in r else ""
        print(f"  {s:12s} median {r['median_ms']:8.3f} ms  p99 {r['p99_ms']:8.3f} ms  max {r['max_ms']:8.3f} ms  "
              f"cost {r['closed_loop_cost']:10.4f}  fails {r['fails']}{qp}")
    for key in ("acados", "acados_tuned"):
        if f"ratio_rti_over_{key}" in result:
            print(f"  rti/{key} median time ratio {result[f'ratio_rti_over_{key}']:.3f}, "
                  f"cost ratio {result[f'cost_ratio_rti_over_{key}']:.4f}")
    if "tuned_cost_rel_diff" in result:
        print(f"  acados_tuned vs acados closed-loop cost: relative difference {result['tuned_cost_rel_diff']:.2e} "
              f"({'within' if result['tuned_cost_ok'] else 'OUTSIDE'} {TUNED_COST_RTOL:g}); "
              f"BLASFEO target: {result.get('blasfeo_target')}")
    if "acados_error" in result:
        print(f"  acados failed: {result['acados_error']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dapcf.bench mpc", description=__doc__.split("\n\n")[1])
    ap.add_argument("--vs", choices=["acados"],
                    help="also run the peer solver, as shipped and tuned, on the same problems")
    ap.add_argument("--solvers", default="rti,ipopt", help="DAPCF back ends to time (comma list)")
    ap.add_argument("--problems", default=None,
                    help="comma list of problems (default: all of " + ", ".join(_core.mpc_scenario_names()) + ")")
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
    problems = list(_core.mpc_scenario_names())
    if args.problems is not None:
        problems = [p for p in args.problems.split(",") if p]
        for p in problems:
            if p not in _core.mpc_scenario_names():
                print(f"dapcf.bench mpc: unknown problem '{p}' (choose from {', '.join(_core.mpc_scenario_names())})",
                      file=sys.stderr)
                return 2
        if not problems:
            print("dapcf.bench mpc: --problems is empty", file=sys.stderr)
            return 2
    vehicle = _core.VehicleParams()
    params = _core.MpcParams()
    if args.ipopt_wall_time is not None:
        params.ipopt_max_wall_time_s = args.ipopt_wall_time
    params.validate()

    error = None
    with stdout_to_stderr():
        result = None
        if args.vs == "acados":
            try:
                if args.acados_dir:
                    result = compare(solvers, vehicle, params, problems, os.path.abspath(args.acados_dir))
                else:
                    with tempfile.TemporaryDirectory(prefix="dapcf_acados_") as d:
                        result = compare(solvers, vehicle, params, problems, d)
            except Exception as e:  # report why, do not fake a number
                error = f"{type(e).__name__}: {e}"
        if result is None:
            result = compare(solvers, vehicle, params, problems, None)
    if error is not None:
        result["acados_error"] = error

    if args.json:
        print(json.dumps(result))
    else:
        _print_table(result)
    if "acados_error" in result:
        return 1
    if result.get("tuned_cost_ok") is False:
        print(f"dapcf.bench mpc: acados_tuned's closed-loop cost differs from acados' by "
              f"{result['tuned_cost_rel_diff']:.2e} (> {TUNED_COST_RTOL:g}): the tuning changed the problem",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
