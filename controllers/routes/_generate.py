"""Deterministic generator of the bundled SYNTHETIC routes ``track.csv`` and ``highway.csv``.

The paper's routes (Navistar Proving Grounds loop, ``fig:NPG_PCC``; a section of I-75,
``fig:Kentucky_PCC``) are measured GPS data that is not public. These two routes only
imitate their shape; they are made of sums of smooth functions (no random numbers, so the
output is identical on every platform and numpy version):

* ``track``: a closed loop of 3000 m sampled every 2.5 m (1201 points, 1200 intervals),
  about 10 m of elevation change climbing to a crest near 1750 m and descending back to
  the start elevation (the loop closes: ``E(s_f) = E(0)``), with millimetre-scale
  "GPS roughness"; ``v_max`` 14 m/s with four sharp turns (``v_max`` 8 m/s) and a rough
  middle section (``v_max`` 10 m/s); ``v_min`` 2.5 m/s (``tab:NPG_parameters``).
* ``highway``: 15.6 km sampled every 10 m (1561 points) with two significant hills
  (about 20 m and 21 m high, grades up to about 1.3 %, climbs from about 3 km and 11 km);
  ``v_max`` 32 m/s and ``v_min`` 25 m/s (``tab:Kentucky_parameters``). The hills are sized
  so that the paper's truck (``tab:truckparameters``, P = 93 kW) can keep ``v >= 25 m/s``
  over them.

The highway's length (:data:`HIGHWAY_LENGTH`) is chosen so that the finish times of
``tab:Kentucky_results`` (PCC 579 s, ACC/CCC 577 s, filter 583 s) can be driven:

* the paper's truck cannot sustain 32 m/s: with ``P = 93 kW``, ``m = 9000 kg``,
  ``k_air = 3.84 kg/m``, ``gamma = 0.006`` (``tab:truckparameters``) its top speed on a
  level road is about 27.4 m/s (``P = v (m g gamma + k_air v^2)``), so the fastest
  drive of a route of length ``L`` takes about ``L / 27.3 m/s`` on these hills;
* the least travel time ``cbfcert pcc`` finds with these limits (v in [25, 32] m/s, the
  power limit, ``v0 = vf = 26 m/s`` as the experiment) is 568.9 s at 15.5 km, 572.4 s at
  15.6 km, 575.8 s at 15.7 km and 579.3 s at 15.8 km: the fastest finish of the table
  (577 s) is drivable only for ``L`` up to about 15.73 km (the 19 km of earlier versions
  needed at least 693 s);
* the slowest drive (``v = v_min = 25 m/s`` throughout) takes ``L / 25``, 624 s at 15.6 km,
  so the slowest finish (583 s) is drivable for ``L >= 14.6 km``;
* the paper names events up to 15.5 km (a faster nCV cutting in at 15.5 km, Sec. C at
  13 km), so the route is at least 15.5 km long.

15.6 km satisfies all four with 4.6 s between the least time and 577 s.

Run from the repository root to regenerate (the files are committed)::

    python -m controllers.routes._generate
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: Length of the synthetic highway [m] (the module docstring says where it comes from).
HIGHWAY_LENGTH = 15600.0


def _blend(s: np.ndarray, centre: float, half_width: float, ramp: float) -> np.ndarray:
    """1 on ``|s - centre| <= half_width``, 0 beyond ``half_width + ramp``, cosine ramp between."""
    d = np.abs(s - centre) - half_width
    w = np.clip(d / ramp, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(math.pi * w))


def track() -> dict[str, np.ndarray]:
    length, step = 3000.0, 2.5
    s = np.linspace(0.0, length, int(round(length / step)) + 1)
    x = s / length  # one period of every term below: the loop closes smoothly
    tau = 2 * math.pi
    elevation = (250.0
                 - 4.0 * np.cos(tau * x - 0.55)
                 + 1.3 * np.sin(2 * tau * x + 0.4)
                 + 0.35 * np.sin(7 * tau * x + 1.0)
                 + 0.12 * np.sin(19 * tau * x + 2.0)
                 # sub-decimetre GPS roughness: wavelengths ~22 m and ~9.6 m, removed by
                 # the 20 m slope window of Route.grade
                 + 0.02 * np.sin(137 * tau * x + 0.3)
                 + 0.015 * np.sin(311 * tau * x + 1.1))
    # speed limits below the track preset's CCC v_max = 15 m/s (controllers/presets/track.toml)
    v_straight, v_turn, v_rough = 14.0, 8.0, 10.0
    v_max = np.full_like(s, v_straight)
    for turn in (420.0, 1010.0, 2180.0, 2690.0):  # sharp turns (blue triangles in the paper)
        v_max -= (v_straight - v_turn) * _blend(s, turn, 40.0, 60.0)
    rough = _blend(s, 1500.0, 220.0, 40.0)  # poor road surface in the middle section
    v_max = np.minimum(v_max, v_straight - (v_straight - v_rough) * rough)
    v_min = np.full_like(s, 2.5)
    elevation = np.round(elevation, 3)
    elevation[-1] = elevation[0]
    return {"s": s, "elevation": elevation, "v_max": np.round(v_max, 2), "v_min": v_min}


def highway() -> dict[str, np.ndarray]:
    length, step = HIGHWAY_LENGTH, 10.0
    s = np.linspace(0.0, length, int(round(length / step)) + 1)

    def hill(centre: float, height: float, sigma: float) -> np.ndarray:
        return height * np.exp(-0.5 * ((s - centre) / sigma) ** 2)

    elevation = (260.0
                 + hill(5200.0, 20.0, 1100.0)
                 + hill(13200.0, 21.0, 1400.0)
                 - 6.0 * np.tanh((s - 9300.0) / 1500.0)  # a gentle valley between the hills
                 + 0.6 * np.sin(2 * math.pi * s / 1700.0 + 0.7)
                 + 0.05 * np.sin(2 * math.pi * s / 230.0 + 0.2))  # small survey ripple
    return {"s": s, "elevation": np.round(elevation, 3), "v_max": np.full_like(s, 32.0),
            "v_min": np.full_like(s, 25.0)}


_HEADERS = {
    "track": [
        "SYNTHETIC test-track loop imitating fig:NPG_PCC (not measured data);",
        "generated by controllers/routes/_generate.py.",
        "3000 m closed loop, 2.5 m sampling; 4 sharp turns and a rough middle section",
        "(lower v_max); E(s_f) = E(0).",
    ],
    "highway": [
        "SYNTHETIC highway section imitating fig:Kentucky_PCC (not measured data);",
        "generated by controllers/routes/_generate.py.",
        "15.6 km, 10 m sampling, two significant hills; v in [25, 32] m/s",
        "(length chosen so that the paper's finish times 577-583 s are drivable, see _generate.py).",
    ],
}


def write(name: str, cols: dict[str, np.ndarray], directory: Path = HERE) -> Path:
    path = directory / f"{name}.csv"
    lines = [f"# {h}" for h in _HEADERS[name]]
    lines.append("# units: s [m], elevation [m], v_max [m/s], v_min [m/s]")
    lines.append("s,elevation,v_max,v_min")
    for s, e, vx, vn in zip(cols["s"], cols["elevation"], cols["v_max"], cols["v_min"]):
        lines.append(f"{s:.1f},{e:.3f},{vx:.2f},{vn:.2f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main() -> None:
    for name, make in (("track", track), ("highway", highway)):
        print(write(name, make()))


if __name__ == "__main__":
    main()
