"""The paper's state symbols, shared by every symbolic form in the toolkit.

``h`` headway [m], ``v`` truck speed [m/s], ``v1`` preceding-vehicle speed [m/s],
``a1`` preceding-vehicle acceleration [m/s^2], ``b = h - rho(v, v1)`` the CBF value [m],
``u`` commanded acceleration [m/s^2].
"""

import sympy

__all__ = ["h", "v", "v1", "a1", "b", "u"]

h, v, v1, a1, b, u = sympy.symbols("h v v1 a1 b u", real=True)
