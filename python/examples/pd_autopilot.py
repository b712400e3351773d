"""A PD depth-heading-speed autopilot for the REMUS 100 on the scenario's reference, with a
send-on-delta trigger.

Run it from the launcher (which appends the node arguments)::

    murmur run scenarios/paper.toml --controller 'python3 python/examples/pd_autopilot.py'

or by hand next to ``murmur-plant`` (see python/README.md). ``--delta X,M,N`` sets the
send-on-delta thresholds (N, N m, N m; default 2,1,1); every other argument is the node's.

The law, at each sample, from the measured state only (no model of the channel, no
adaptation):

1. guidance: the velocity wanted is the reference's velocity plus a proportional pull
   towards the reference point, ``v_c = eta_d_dot + K_p (eta_d - eta)`` (each axis of the
   pull capped at ``pull_max``); its speed ``U_d = |v_c|``, course
   ``chi_d = atan2(v_c_y, v_c_x)`` and flight-path angle ``gamma_d = asin(v_c_z / U_d)``
   (NED: z positive down);
2. the heading and pitch that give that course and flight path with the vehicle's own
   sideslip and angle of attack: ``psi_d = chi_d - atan2(v, u)``,
   ``theta_d = atan2(w, u) - gamma_d``; the speed wanted is cut while the nose points
   away (``U_d cos^8`` of the heading and pitch errors): at the start, it turns first;
3. heading and pitch as PD loops through the body rates: the Euler rates wanted
   ``k_psi wrap(psi_d - psi) + (the reference's turn rate)`` and ``k_theta (theta_d -
   theta)``, mapped to body rates ``q_d``, ``r_d`` at the current roll, the turn rate kept
   under ``turn_budget / u`` (the REMUS has no roll control: a fast turn at speed rolls
   it over); then ``tau_m = I_y k_rate (q_d - q)`` and ``tau_n = I_z k_rate (r_d - r)``
   with the quadratic damping, the Munk moment and (pitch) the restoring moment fed
   forward; surge ``tau_x = m_u k_u (U_d - u) - X_u|u| U_d |U_d|`` (the drag fed forward);
4. with ``[vehicle.actuators]`` on, each component clipped to what the propeller and the
   fins can give at the current speed.

On ``scenarios/paper.toml`` it keeps |s_i| under 3 cm after 10 s (the funnel's steady
width is 0.7 m), sending about one sample in nine with the default thresholds.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

try:
    import murmur
except ImportError:  # run from a checkout without `pip install ./python`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import murmur

# Prestero's REMUS 100 (the scenario's `vehicle.set = "prestero"`).
MASS_KG = 299.0 / 9.81
X_UDOT = -0.93  # kg
X_UU = -1.62  # kg/m
I_YY, M_QDOT, M_QQ, M_UW = 3.45, -4.88, -188.0, 24.0
I_ZZ, N_RDOT, N_RR, N_UV = 3.45, -4.88, -94.0, -24.0
BG_W = 0.0196 * 299.0  # z_g W, N m: the pitch and roll restoring moment


@dataclass
class Gains:
    """The autopilot's gains (s and rad units; the moments are scaled by the inertias)."""

    k_pos: tuple[float, float, float] = (1.2, 1.0, 1.0)  # 1/s, the pull towards eta_d
    pull_max: float = 12.0  # m/s, per axis
    k_u: float = 4.0  # 1/s, surge speed
    k_theta: float = 6.0  # 1/s, pitch -> pitch rate wanted
    k_psi: float = 6.0  # 1/s, heading -> turn rate wanted
    k_rate: float = 30.0  # 1/s, body rates q and r
    #: The largest u |r| (m/s x rad/s) asked for: faster turns at speed roll the vehicle
    #: over (it has no roll control; z_g W alone rights it).
    turn_budget: float = 4.0
    rate_max: float = 4.0  # rad/s
    #: With `[vehicle.actuators]` on, the least speed asked for (fin authority grows with
    #: u^2 and is zero at rest), m/s.
    min_speed: float = 1.0


def wrap(a: float) -> float:
    """The angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


class Reference:
    """eta_d(t) and its derivative for the scenario's `[reference]` (helix or line)."""

    def __init__(self, ref: dict[str, Any]) -> None:
        self.kind = ref.get("kind", "helix")
        if self.kind == "helix":
            self.radius = float(ref.get("radius_m", 30.0))
            self.rate = float(ref.get("rate_rad_s", 0.15))
            self.descent = float(ref.get("descent_m_s", 2.0))
            self.centre = [float(c) for c in ref.get("centre_m", [0.0, 0.0, 0.0])]
        elif self.kind == "line":
            self.start = [float(c) for c in ref["start_m"]]
            self.velocity = [float(c) for c in ref["velocity_m_s"]]
        else:
            raise ValueError(f"pd_autopilot follows a helix or a line, not {self.kind!r}")

    def at(self, t: float) -> tuple[list[float], list[float], float]:
        """(eta_d, eta_d_dot, the horizontal turn rate) at t."""
        if self.kind == "helix":
            r, w, c = self.radius, self.rate, self.centre
            s, co = math.sin(w * t), math.cos(w * t)
            return (
                [c[0] + r * co, c[1] + r * s, c[2] + self.descent * t],
                [-r * w * s, r * w * co, self.descent],
                w,
            )
        p = [a + v * t for a, v in zip(self.start, self.velocity)]
        return p, list(self.velocity), 0.0


class Limits:
    """What `[vehicle.actuators]` lets the vehicle produce (None: off, tau as commanded)."""

    def __init__(self, scenario: dict[str, Any]) -> None:
        act = scenario.get("vehicle", {}).get("actuators", {})
        self.on = bool(act.get("enabled", False))
        thrust = act.get("thrust", {})
        kind = thrust.get("kind", "unlimited")
        self.max_thrust = math.inf
        if kind == "limit":
            self.max_thrust = float(thrust["max_n"])
        elif kind == "propeller":
            c = float(thrust.get("coefficient", 1.569759e-4))
            n = float(thrust.get("max_rpm", 1525.0)) * 2 * math.pi / 60
            self.max_thrust = c * n * n
        fins = act.get("fins", {})
        self.max_fin = math.radians(float(fins.get("max_angle_deg", 20.0)))
        self.m_fin = abs(float(fins.get("m_uu_delta_s", -6.15)))
        self.n_fin = abs(float(fins.get("n_uu_delta_r", -6.15)))

    def clip(self, tau: Sequence[float], u: float) -> tuple[float, float, float]:
        if not self.on:
            return (tau[0], tau[1], tau[2])
        uu = u * u
        lim = (self.max_thrust, self.m_fin * uu * self.max_fin, self.n_fin * uu * self.max_fin)
        x, m, n = (max(-l, min(l, v)) for v, l in zip(tau, lim))
        return (x, m, n)


class PdLaw:
    """The PD autopilot (module docs): the command for one measured state."""

    def __init__(self, scenario: dict[str, Any], gains: Gains | None = None) -> None:
        self.g = gains or Gains()
        self.ref = Reference(scenario.get("reference", {"kind": "helix"}))
        self.limits = Limits(scenario)

    def __call__(self, t: float, s: murmur.Sample) -> tuple[tuple[float, float, float], dict[str, float]]:
        g = self.g
        eta_d, v_d, turn = self.ref.at(t)
        cap = g.pull_max
        pull = [max(-cap, min(cap, k * (a - b))) for k, a, b in zip(g.k_pos, eta_d, s.eta)]
        vc = [a + b for a, b in zip(v_d, pull)]
        speed = max(math.sqrt(sum(v * v for v in vc)), 0.1)
        chi_d = math.atan2(vc[1], vc[0])
        gamma_d = math.asin(max(-1.0, min(1.0, vc[2] / speed)))
        phi, theta, psi = s.zeta
        u, v, w, _, q, r = s.varpi
        u_eff = max(u, 0.5)
        psi_d = chi_d - math.atan2(v, u_eff)
        theta_d = math.atan2(w, u_eff) - gamma_d
        theta_d = max(-1.2, min(1.2, theta_d))
        # Slow down while the nose points away from where the vehicle should go: turn
        # first (a large error in heading or pitch would carry it off the reference).
        align = max(0.0, math.cos(wrap(psi_d - psi))) * max(0.0, math.cos(theta_d - theta))
        speed *= align**8
        if self.limits.on:
            # Real fins need flow: keep moving, or the vehicle can never turn.
            speed = max(speed, g.min_speed)
        # Euler-angle rates wanted, then the body rates that give them at this roll.
        turn_max = min(g.rate_max, g.turn_budget / max(abs(u), 0.5))
        psi_rate = max(-turn_max, min(turn_max, g.k_psi * wrap(psi_d - psi) + turn))
        theta_rate = max(-g.rate_max, min(g.rate_max, g.k_theta * (theta_d - theta)))
        sp, cp, ct = math.sin(phi), math.cos(phi), math.cos(theta)
        q_d = theta_rate * cp + psi_rate * ct * sp
        r_d = -theta_rate * sp + psi_rate * ct * cp
        m_u = MASS_KG - X_UDOT
        tau_x = m_u * g.k_u * (speed - u) - X_UU * speed * abs(speed)
        tau_m = (
            (I_YY - M_QDOT) * g.k_rate * (q_d - q)
            - M_QQ * q * abs(q)
            - M_UW * u * w
            + BG_W * math.sin(theta) * cp
        )
        tau_n = (I_ZZ - N_RDOT) * g.k_rate * (r_d - r) - N_RR * r * abs(r) - N_UV * u * v
        tau = self.limits.clip((tau_x, tau_m, tau_n), u)
        errors = {
            "e_x": s.eta[0] - eta_d[0],
            "e_y": s.eta[1] - eta_d[1],
            "e_z": s.eta[2] - eta_d[2],
            "speed_d": speed,
            "psi_d": psi_d,
            "theta_d": theta_d,
        }
        return tau, errors


class PdAutopilot(murmur.Controller):
    """The PD law with a send-on-delta trigger: a command is sent when any component
    differs from the last one sent by more than its threshold (and at the first sample)."""

    def __init__(self, delta: Sequence[float] = (2.0, 1.0, 1.0), gains: Gains | None = None) -> None:
        self.delta = tuple(float(d) for d in delta)
        self.gains = gains
        self.sent: tuple[float, float, float] | None = None

    def on_start(self, info: murmur.RunInfo) -> None:
        if info.regime != "paper":
            raise ValueError("pd_autopilot sends commands: use a scenario without the predictor")
        self.law = PdLaw(info.scenario, self.gains)

    def trigger(self, k_tau: tuple[float, float, float]) -> bool:
        return self.sent is None or any(
            abs(a - b) > d for a, b, d in zip(k_tau, self.sent, self.delta)
        )

    def on_sample(self, t: float, sample: Any) -> murmur.Command | None:
        tau, values = self.law(t, sample)
        self.log(tau_check_x=tau[0], tau_check_m=tau[1], tau_check_n=tau[2], **values)
        if not self.trigger(tau):
            return None
        self.sent = tau
        return murmur.Command(*tau)


def split_option(argv: list[str], name: str) -> tuple[str | None, list[str]]:
    """Takes ``--name VALUE`` / ``--name=VALUE`` out of ``argv``."""
    rest: list[str] = []
    value: str | None = None
    it = iter(argv)
    for a in it:
        if a == name:
            value = next(it, None)
            if value is None:
                sys.exit(f"{name} needs a value")
        elif a.startswith(name + "="):
            value = a.split("=", 1)[1]
        else:
            rest.append(a)
    return value, rest


def parse_triple(text: str, name: str) -> tuple[float, float, float]:
    try:
        x, m, n = (float(p) for p in text.split(","))
    except ValueError:
        sys.exit(f"{name} needs three numbers X,M,N, got {text!r}")
    return (x, m, n)


if __name__ == "__main__":
    delta, argv = split_option(sys.argv[1:], "--delta")
    murmur.run(
        PdAutopilot(parse_triple(delta, "--delta") if delta else (2.0, 1.0, 1.0)), argv
    )
