"""Open-loop runs of the C++ simulator, returned as numpy arrays.

>>> from dapcf.simulation import open_loop
>>> run = open_loop(commands, steps_per_command=10)        # commands: (K, 4) rotor thrusts [N]
>>> run.t, run.p_W, run.q_WB, run.v_W, run.w_B, run.thrust_N
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Optional

import numpy as np

from ._core import ConfigError, SimulatorParams, Simulator, VehicleParams, VehicleState


@dataclass(frozen=True)
class OpenLoopRun:
    t: np.ndarray          # (K,) s
    x: np.ndarray          # (K, 17) paper state [p, q(wxyz), v, w_B, t]
    force_W: np.ndarray    # (K, 3) true external force
    torque_B: np.ndarray   # (K, 3) true external torque

    @property
    def p_W(self) -> np.ndarray:
        return self.x[:, 0:3]

    @property
    def q_WB(self) -> np.ndarray:
        return self.x[:, 3:7]

    @property
    def v_W(self) -> np.ndarray:
        return self.x[:, 7:10]

    @property
    def w_B(self) -> np.ndarray:
        return self.x[:, 10:13]

    @property
    def thrust_N(self) -> np.ndarray:
        return self.x[:, 13:17]


def open_loop(
    commands: np.ndarray,
    steps_per_command: int = 1,
    vehicle: Optional[VehicleParams] = None,
    params: Optional[SimulatorParams] = None,
    initial: Optional[VehicleState] = None,
    effects: Iterable = (),
    seed: int = 0,
    every_step: bool = False,
) -> OpenLoopRun:
    """Run rotor-thrust commands (each held ``steps_per_command`` physics steps) open loop."""
    cmds = np.ascontiguousarray(np.asarray(commands, dtype=float))
    if cmds.ndim != 2 or cmds.shape[1] != 4:
        raise ConfigError(f"commands: expected shape (K, 4), got {cmds.shape}")
    vehicle = vehicle or VehicleParams()
    sim = Simulator(vehicle, params or SimulatorParams())
    for e in effects:
        sim.add_effect(e)
    if initial is None:
        initial = VehicleState.hover(np.zeros(3), vehicle.hover_thrust_per_rotor_N())
    sim.reset(initial, seed)
    out = sim.run_open_loop(cmds, steps_per_command, every_step)
    return OpenLoopRun(t=out["t"], x=out["x"], force_W=out["force_W"], torque_B=out["torque_B"])
