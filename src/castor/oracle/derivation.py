"""Symbolic derivation of the castor's kinematics and dynamics (sympy).

This module is the derivation of record: it builds every expression from
the geometric definitions of docs/model.md (nothing is transcribed from the
paper's printed equations, which contain typos) and writes the numeric
module ``_generated.py`` and the same expressions in C,
``castor/native/csrc/castor_terms.h``. Run ``python -m castor.oracle.derivation``
after a change; ``tests/test_generated_current.py`` (and ``tests/test_kernel.py``
for the C terms) fails while they are stale. sympy is needed only here, never
at run time.

Conventions (docs/model.md section 1):
    q = [x, y, z, delta, psi, theta]: hinge A, steer, camber, wheel spin.
    R_a = R_y(-rake) R_z(delta) R_x(psi); arm axes x' y' z' = columns of R_a.
    C = A + R_a (d, 0, -h), G = A + R_a (x_G0, y_G0, z_G0), axle a = R_a e_y.
    Arm angular velocity in arm axes [psid, deltad sin psi, deltad cos psi].
    Wheel angular velocity omega_a + thetad a; wheel inertia diag(Iwx, Iwy,
    Iwz) in C x''y''z'': y'' = a, x'' = heading e_l (horizontal), z'' = x'' x y''.
    Contact: u = normalize(e_z - (e_z.a) a), P = C - R u, heading
    e_l = normalize(a x e_z), lateral e_t = e_z x e_l.

Generated functions (all scalars in, flat tuples out, state order q above):
    dynamics_terms(q, qd, p) -> M (36, row major), h (6), Qg (6), A (3x6), Adot_qd (3)
        M: mass matrix; h = dT/dq - Mdot qd (Coriolis, gyroscopic);
        Qg = -dV_gravity/dq; A: rows e_l.v_P, e_t.v_P, e_z.v_P of the wheel's
        material point at P; Adot_qd = (dA/dt) qd.
    contact_rows(q, p) -> A (3x6)
    geometry(q, p) -> P (3), C (3), G (3), e_l (3), e_t (3), axle a (3), steer axis (3), camber axis (3)
    energy(q, qd, p) -> T, V_gravity
    newton_euler(q, qd, qdd, p) -> sum m a_G (3), L_A (3), sum m rho (3), rho_P (3)
        L_A = sum over bodies of rho x m a_G + dH_G/dt, rho = G - A.
    tyre_rows(q, p) -> heading-rate row (6), rolling-speed row (6), wheel-plane yaw-rate row (6)
        r_h = e_t . de_l/dt (rate of the heading e_l about e_z), V = e_l . v_C and
        r = e_z . omega_arm, each linear in qd (docs/model.md, the elastic tyre).
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from castor.spec.schema import TERMS_PARAMETERS

GENERATED = pathlib.Path(__file__).with_name("_generated.py")
GENERATED_C = pathlib.Path(__file__).resolve().parents[1] / "native" / "csrc" / "castor_terms.h"

SUPPORT_SYMBOLS = ("psi_support", "r_support", "rd_support")   # the support's heading, yaw rate, yaw acceleration

PARAM_SYMBOLS = TERMS_PARAMETERS        # the generated terms' parameter vector, in castor.spec's order


def _rot(axis: str, angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    if axis == "x":
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class Derivation:
    """All symbolic quantities of the castor, built once.

    The support (the vehicle that carries the hinge A) moves in the plane and yaws: its heading
    psi_support(t), yaw rate r_support and yaw acceleration rd_support are the rheonomic symbols w. The steer axis
    is fixed in the support frame, so the arm's orientation in the ground frame is
    R_z(psi_support) R_a. Every body-relative vector is built in support-frame components (where it does
    not depend on psi_support); scalars (energies, constraint rows) are the same in any frame, and the
    ground-frame vectors (geometry, Newton-Euler) are R_z(psi_support) times the support-frame ones.
    The hinge's coordinates x, y, z stay in the ground frame, so psi_support enters through the
    support-frame components of A's velocity, R_z(psi_support)^T [xd, yd, zd].

    The time derivative of a vector's support-frame components c(q, qd, w) as seen from the
    ground is D(c) = dc/dq qd + dc/dqd qdd + dc/dpsi_s r_support + dc/dr_s rd_support + r_support e_z x c.
    """

    def __init__(self) -> None:
        self.q = sp.Matrix(sp.symbols("x y z delta psi theta"))
        self.qd = sp.Matrix(sp.symbols("xd yd zd deltad psid thetad"))
        self.qdd = sp.Matrix(sp.symbols("xdd ydd zdd deltadd psidd thetadd"))
        self.w = sp.Matrix(sp.symbols(" ".join(SUPPORT_SYMBOLS)))
        self.p = sp.symbols(" ".join(PARAM_SYMBOLS))
        (ma, mw, Iax, Iay, Iaz, Iwx, Iwy, Iwz, R, rake, d, h, xg, yg, zg, g) = self.p
        x, y, z, delta, psi, theta = self.q
        xd, yd, zd, deltad, psid, thetad = self.qd
        psi_support, r_support, rd_support = self.w
        ez = sp.Matrix([0, 0, 1])
        Rz = _rot("z", psi_support)
        self.Rz = Rz

        # support-frame components (no psi_support)
        Ra = _rot("y", -rake) * _rot("z", delta) * _rot("x", psi)
        rho_C = Ra * sp.Matrix([d, 0, -h])          # C - A
        rho_G = Ra * sp.Matrix([xg, yg, zg])        # G - A
        axle = Ra[:, 1]
        steer_axis = _rot("y", -rake) * ez
        camber_axis = Ra[:, 0]
        az = axle[2]
        s = sp.sqrt(1 - az**2)                      # |e_z - az a| = |a x e_z|
        u = (ez - az * axle) / s
        rho_P = rho_C - R * u                       # P - A
        e_l = axle.cross(ez) / s
        e_t = ez.cross(e_l)
        A = sp.Matrix([x, y, z])

        # ground-frame vectors
        self.C = A + Rz * rho_C
        self.G = A + Rz * rho_G
        self.P = A + Rz * rho_P
        self.axle, self.e_l, self.e_t = Rz * axle, Rz * e_l, Rz * e_t
        self.steer_axis, self.camber_axis = Rz * steer_axis, Rz * camber_axis
        self.support_axes = (Rz[:, 0], Rz[:, 1])     # forward e_f and lateral e_s of the support

        # velocities and angular velocities (support-frame components)
        v_A = Rz.T * self.qd[0:3, 0]
        frame = r_support * ez                             # the support frame's angular velocity

        def velocity(rho: sp.Matrix) -> sp.Matrix:   # of the point A + R_z rho, rho fixed in the arm
            return v_A + rho.jacobian(self.q) * self.qd + frame.cross(rho)

        omega_arm_body = sp.Matrix([psid, deltad * sp.sin(psi), deltad * sp.cos(psi)])
        omega_arm = Ra * omega_arm_body + frame
        omega_wheel = omega_arm + thetad * axle
        I_arm = Ra * sp.diag(Iax, Iay, Iaz) * Ra.T
        z2 = e_l.cross(axle)
        I_wheel = Iwx * e_l * e_l.T + Iwy * axle * axle.T + Iwz * z2 * z2.T
        v_G, v_C = velocity(rho_G), velocity(rho_C)
        H_arm = I_arm * omega_arm          # about G
        H_wheel = I_wheel * omega_wheel    # about C
        self.T = (ma * v_G.dot(v_G) + mw * v_C.dot(v_C) + omega_arm.dot(H_arm) + omega_wheel.dot(H_wheel)) / 2
        self.V = g * (ma * self.G[2] + mw * self.C[2])

        # Lagrange with a rheonomic frame: T = qd^T M qd / 2 + qd^T B r_support + T0 r_support^2 / 2, the momentum
        # p = M qd + B r_support, M qdd = h + Q with h = dT/dq - dp/dt (without M qdd). M and B depend on
        # delta, psi and psi_support; T0 on delta, psi.
        self.M = sp.hessian(self.T, self.qd)
        self.B = sp.Matrix([self.T]).jacobian(self.qd).T.diff(r_support)
        moving = (3, 4)
        h = sp.zeros(6, 1)
        T0 = self.T.diff(r_support, 2)
        for k in moving:
            dM, dB = self.M.diff(self.q[k]), self.B.diff(self.q[k])
            h[k] += ((self.qd.T * dM * self.qd)[0] / 2 + (self.qd.T * dB)[0] * r_support
                     + T0.diff(self.q[k]) * r_support**2 / 2)
            h -= (dM * self.qd + dB * r_support) * self.qd[k]
        h -= ((self.M.diff(psi_support) * self.qd + self.B.diff(psi_support) * r_support) * r_support
              + self.B * rd_support)
        self.h = h
        self.Qg = -sp.Matrix([self.V]).jacobian(self.q).T

        # contact: material point of the wheel at P; rows . qd + rows_r = e . v_P (rows_r: the
        # velocity the support's yaw gives it), so the constraint is A qd = -rows_r
        v_P = v_C + omega_wheel.cross(rho_P - rho_C)
        rows = sp.Matrix([e_l.dot(v_P), e_t.dot(v_P), ez.dot(v_P)])
        self.A = rows.jacobian(self.qd)
        self.contact_rhs = -rows.diff(r_support) * r_support
        self.Adot_qd = sp.zeros(3, 1)                # d(rows)/dt less A qdd
        for k in moving:
            self.Adot_qd += rows.diff(self.q[k]) * self.qd[k]
        self.Adot_qd += rows.diff(psi_support) * r_support + rows.diff(r_support) * rd_support
        self.z_P = self.P[2]

        # elastic tyre: heading yaw rate r_h = e_t . de_l/dt, rolling speed V = e_l . v_C and the
        # wheel plane's yaw rate r = e_z . omega_arm, each a row . qd plus the support's part
        de_l = e_l.jacobian(self.q) * self.qd + frame.cross(e_l)
        tyre = sp.Matrix([e_t.dot(de_l), e_l.dot(v_C), ez.dot(omega_arm)])
        tyre_rows = tyre.jacobian(self.qd)
        self.heading_rate_row, self.rolling_speed_row, self.yaw_rate_row = (tyre_rows[i, :] for i in range(3))
        self.tyre_offsets = tyre.diff(r_support) * r_support    # tyre is linear in (qd, r_support)

        # support rows: e_f . qd and e_s . qd (A's velocity along the support's axes); their rate less
        # e qdd is de/dt . qd = r_support e_s . qd and -r_support e_f . qd
        e_f, e_s = self.support_axes
        self.support_rows = (e_f.T.row_join(sp.zeros(1, 3)), e_s.T.row_join(sp.zeros(1, 3)))
        self.support_rates = sp.Matrix([r_support * e_s.dot(self.qd[0:3, 0]), -r_support * e_f.dot(self.qd[0:3, 0])])

        # Newton-Euler pieces in ground components: accelerations from D (the class docstring)
        def D(vec: sp.Matrix) -> sp.Matrix:
            return (vec.jacobian(self.q) * self.qd + vec.jacobian(self.qd) * self.qdd
                    + vec.diff(psi_support) * r_support + vec.diff(r_support) * rd_support + frame.cross(vec))

        a_G, a_C = D(v_G), D(v_C)
        sum_ma = ma * a_G + mw * a_C
        L_A = rho_G.cross(ma * a_G) + rho_C.cross(mw * a_C) + D(H_arm) + D(H_wheel)
        self.sum_ma = Rz * sum_ma
        self.L_A = Rz * L_A
        self.sum_m_rho = Rz * (ma * rho_G + mw * rho_C)
        self.rho_P = Rz * rho_P


def _flatten(m: sp.Matrix) -> list[sp.Expr]:
    return list(m)


class _Printer(PythonCodePrinter):
    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:  # x**2 -> x*x
        if expr.exp == 2:    # parenthesized whole: the Mul printer may put it in a denominator
            return f"(({self._print(expr.base)})*({self._print(expr.base)}))"
        if expr.exp == -1:
            return f"1.0/({self._print(expr.base)})"
        return super()._print_Pow(expr, rational)


def _function(name: str, args: Sequence[str], doc: str, exprs: list[sp.Expr]) -> str:
    printer = _Printer({"fully_qualified_modules": False, "standard": "python3"})
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    body = ", ".join(printer.doprint(e) for e in reduced)
    lines.append(f"    return ({body},)")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class GeneratedFunction:
    """One function of the generated code: its extra arguments besides q and p, its docstring, and
    its output as named parts (the C header's CASTOR_<PREFIX>_<PART> offsets)."""

    name: str
    prefix: str                      # of the C offsets
    extra: tuple[str, ...]           # "qd", "qdd"
    doc: str
    parts: tuple[tuple[str, list], ...]

    @property
    def exprs(self) -> list:
        return [e for _, part in self.parts for e in part]


def functions(d: Derivation) -> tuple[GeneratedFunction, ...]:
    """The generated functions, in file order: the one table that _generated.py, castor_terms.h
    and the test of their currency (tests/test_generated_current.py) are written from."""
    f = _flatten
    return (
        GeneratedFunction("dynamics_terms", "DYN", ("qd", "w"),
                          "M (36), h (6), Qg (6), A (18), Adot_qd (3), contact rhs c (3), B (6).",
                          (("M", f(d.M)), ("H", f(d.h)), ("QG", f(d.Qg)), ("A", f(d.A)), ("ADOT_QD", f(d.Adot_qd)),
                           ("CONTACT_C", f(d.contact_rhs)), ("B", f(d.B)))),
        GeneratedFunction("contact_rows", "ROWS", ("w",),
                          "A (18): contact rows e_l.v_P, e_t.v_P, e_z.v_P, row major; c (3): A qd = c.",
                          (("LONG", f(d.A)[0:6]), ("LAT", f(d.A)[6:12]), ("NORMAL", f(d.A)[12:18]),
                           ("C", f(d.contact_rhs)))),
        GeneratedFunction("contact_height", "HEIGHT", (), "z_P (1): height of the contact point above the ground [m].",
                          (("Z_P", [d.z_P]),)),
        GeneratedFunction("geometry", "GEO", ("w",),
                          "P, C, G, e_l, e_t, axle, steer axis, camber axis (3 each, ground frame).",
                          (("P", f(d.P)), ("C", f(d.C)), ("G", f(d.G)), ("E_L", f(d.e_l)), ("E_T", f(d.e_t)),
                           ("AXLE", f(d.axle)), ("STEER_AXIS", f(d.steer_axis)), ("CAMBER_AXIS", f(d.camber_axis)))),
        GeneratedFunction("energy", "ENERGY", ("qd", "w"), "T, V_gravity [J].", (("T", [d.T]), ("V", [d.V]))),
        GeneratedFunction("newton_euler", "NE", ("qd", "qdd", "w"),
                          "sum m a_G (3), L_A (3), sum m rho (3), rho_P (3), ground frame.",
                          (("SUM_MA", f(d.sum_ma)), ("L_A", f(d.L_A)), ("SUM_M_RHO", f(d.sum_m_rho)),
                           ("RHO_P", f(d.rho_P)))),
        GeneratedFunction("tyre_rows", "TYRE", ("w",),
                          "heading-rate row, rolling-speed row, yaw-rate row (6 each), their offsets (3): "
                          "value = row . qd + offset.",
                          (("HEADING", f(d.heading_rate_row)), ("ROLLING", f(d.rolling_speed_row)),
                           ("YAW", f(d.yaw_rate_row)), ("OFFSET", f(d.tyre_offsets)))),
        GeneratedFunction("support_rows", "SUP", ("qd", "w"),
                          "forward row e_f, lateral row e_s (6 each): A's velocity along the support's axes is "
                          "row . qd; their rates less row . qdd (2).",
                          (("FORWARD", f(d.support_rows[0])), ("LATERAL", f(d.support_rows[1])),
                           ("RATES", f(d.support_rates)))),
    )


def generate(d: Derivation | None = None) -> str:
    """Source text of ``_generated.py``."""
    d = Derivation() if d is None else d
    names = {a: ", ".join(str(s) for s in getattr(d, a)) for a in ("q", "qd", "qdd", "w")}
    params = ", ".join(PARAM_SYMBOLS)
    unpack_p = f"    {params}, = p\n"
    chunks = []
    for fn in functions(d):
        text = _function(fn.name, ["q", *fn.extra, "p"], fn.doc, fn.exprs)
        head, rest = text.split("\n", 2)[0:2], text.split("\n", 2)[2]
        unpack = "".join(f"    {names[a]}, = {a}\n" for a in ("q", *fn.extra))
        chunks.append("\n".join(head) + "\n" + unpack + unpack_p + rest)

    header = ('"""Generated by castor.oracle.derivation: do not edit.\n\n'
              "State order q = [x, y, z, delta, psi, theta]; support motion w = [psi_support, r_support, rd_support];\n"
              f"parameter order p = [{params}].\n"
              '"""\n# fmt: off\n# ruff: noqa\n'
              "from math import sin, cos, sqrt, tan\n\n"
              f"PARAM_ORDER = {PARAM_SYMBOLS!r}\nSUPPORT_ORDER = {SUPPORT_SYMBOLS!r}\n\n\n")
    return header + "\n\n".join(chunks)


def _c_function(name: str, args: Sequence[str], unpack: list[str], exprs: list[sp.Expr]) -> str:
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [f"static void {name}({', '.join(args)})", "{"]
    lines += [f"    {line}" for line in unpack]
    for sym, expr in replacements:
        lines.append(f"    const double {sym} = {sp.ccode(expr, standard='c99')};")
    for i, e in enumerate(reduced):
        lines.append(f"    out[{i}] = {sp.ccode(e, standard='c99')};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _offsets(prefix: str, parts: Sequence[tuple[str, list]]) -> list[str]:
    """#defines of where each part of a function's output starts, and of its size."""
    lines, at = [], 0
    for name, exprs in parts:
        lines.append(f"#define CASTOR_{prefix}_{name} {at}")
        at += len(exprs)
    return lines + [f"#define CASTOR_{prefix}_SIZE {at}"]


def generate_c(d: Derivation | None = None) -> str:
    """Source text of ``castor_terms.h``: the same expressions as C functions, and the layout of
    each function's output as named offsets (``CASTOR_DYN_M`` ...), so that no caller indexes by hand."""
    d = Derivation() if d is None else d

    def unpack(name: str, syms: Sequence[sp.Symbol]) -> list[str]:
        return [f"const double {s} = {name}[{i}];" for i, s in enumerate(syms)]

    unpacked = {a: unpack(a, getattr(d, a)) for a in ("q", "qd", "qdd", "w")}
    up_p = unpack("p", d.p)
    pa, oa = "const double *p", "double *out"
    parts, defines = [], ["/* where each part of a function's output starts (row-major matrices) */"]
    for fn in functions(d):
        args = [f"const double *{a}" for a in ("q", *fn.extra)] + [pa, oa]
        body = [line for a in ("q", *fn.extra) for line in unpacked[a]] + up_p
        parts.append(_c_function(fn.name, args, body, fn.exprs))
        if fn.prefix != "HEIGHT":
            defines += _offsets(fn.prefix, fn.parts)
    header = ("/* Generated by castor.oracle.derivation: do not edit.\n"
              " * State order q = [x, y, z, delta, psi, theta];\n"
              " * support motion w = [psi_support, r_support, rd_support];\n"
              f" * parameter order p = [{', '.join(PARAM_SYMBOLS)}].\n"
              " * Same expressions and output layout as _generated.py. */\n"
              "#ifndef CASTOR_TERMS_H\n#define CASTOR_TERMS_H\n#include <math.h>\n\n")
    # unused unpacked names are expected: silence the compiler about them
    return (header + "\n".join(defines) + "\n\n#if defined(__GNUC__)\n"
            "#pragma GCC diagnostic ignored \"-Wunused-variable\"\n#endif\n\n" + "\n".join(parts) + "\n#endif\n")


def main() -> None:
    d = Derivation()
    GENERATED.write_text(generate(d))
    print(f"wrote {GENERATED}")
    GENERATED_C.write_text(generate_c(d))
    print(f"wrote {GENERATED_C}")


if __name__ == "__main__":
    main()
