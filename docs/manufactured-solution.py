#!/usr/bin/env python3
"""Independent sympy derivation of the manufactured solution (variant A and B) on the unit sphere.

Rerun:  python3 docs/manufactured-solution.py        (sympy >= 1.12; about 10 s)

What it does
  1. Codes u, p from their *definitions* (stream function psi, potential chi, normal part u_n),
     as functions of the unit point y = X / |X|, i.e. the normally constant extension F^e(X) = F(X/|X|).
  2. Differentiates in R^3 with the chain rule for rho = |X|^{-1}  (d rho / d X_k = -X_k rho^3),
     projects with P = I - nu nu^T, nu = X rho, and builds
         G(u) = (grad u^e) P,  grad_P u = P G,  div_P u = tr G,  sigma = (grad_P u + grad_P u^T)/2,
         (div_S sigma)_i = sum_j (grad sigma_ij^e P)_j,
         f = u - (2/Re) div_S sigma + grad_S p + p H nu,   H = -div_S nu  (computed, not assumed),
         g = div_P u.
  3. Restricts to S (rho = 1, |X| = 1) and reduces every polynomial modulo x0^2 + x1^2 + x2^2 - 1.
  4. Compares with the closed forms of the independently derived solution supplied with the
     project brief (its section 3)
     (copied below verbatim) by reducing the difference modulo the sphere ideal.
  5. Prints the exact L2 norms (monomial integrals on S) and checks the normal-part identities
     nu . div_S sigma = sigma : B and nu . f = u_n + (2/Re) g - 2 p.
  6. Prints the closed forms of f, g, G(u) for pasting into src/verify/manufactured.rs.
Exit code 0 iff every comparison holds.
"""
import sys

import sympy as sp

X = sp.symbols("X0:3", real=True)          # ambient point
rho = sp.Symbol("rho", positive=True)      # stands for 1/|X|
x0, x1, x2 = x = sp.symbols("x0:3", real=True)
Re, c, d = sp.symbols("Re c d", nonzero=True)
SPHERE = x0**2 + x1**2 + x2**2 - 1


def D(expr, k):
    """Ambient partial derivative d/dX_k of an expression in X and rho = |X|^{-1}."""
    return sp.diff(expr, X[k]) + sp.diff(expr, rho) * (-X[k] * rho**3)


Y = [X[i] * rho for i in range(3)]         # y = X/|X|, the lifted point; also nu = y
nu = sp.Matrix(Y)
P = sp.eye(3) - nu * nu.T


def on_s(expr):
    """Restrict to S: rho = 1, X = x, reduce modulo |x|^2 - 1 (canonical remainder, lex order)."""
    e = sp.expand(sp.sympify(expr).subs(rho, 1).subs(dict(zip(X, x))))
    if e == 0:
        return sp.Integer(0)
    poly = sp.Poly(e, x0, x1, x2)
    _, r = sp.reduced(poly.as_expr(), [SPHERE], x2, x1, x0, order="lex")
    return sp.expand(r)


def surf_grad_row(F):
    """Row vector grad_S F = (grad F^e)^T P (ambient derivatives projected with P)."""
    return sp.Matrix([[D(F, k) for k in range(3)]]) * P


def G_of(vec):
    """G(v) = grad_S v, row i = grad_S v_i."""
    return sp.Matrix.vstack(*[surf_grad_row(vec[i]) for i in range(3)])


def build(u_n_of_y, p_of_y):
    y0, y1, y2 = Y
    # stream function and potential, ambient gradients evaluated at y (coded from the definitions)
    yy = sp.symbols("yy0:3")
    psi = yy[0] * yy[1] * yy[2] + yy[2]
    chi = yy[0] ** 2 * yy[1]
    sub = dict(zip(yy, Y))
    gpsi = sp.Matrix([sp.diff(psi, v) for v in yy]).subs(sub)
    gchi = sp.Matrix([sp.diff(chi, v) for v in yy]).subs(sub)
    yv = sp.Matrix(Y)
    u_T = yv.cross(gpsi) + gchi - (yv.dot(gchi)) * yv
    u_n = u_n_of_y(y0, y1, y2)
    u = u_T + u_n * nu
    p = p_of_y(y0, y1, y2)

    G = G_of(u)
    gradP = P * G
    sigma = (gradP + gradP.T) / 2
    div_P = gradP.trace()  # = tr G on S (P G and G have the same trace since G P = G)
    # div_S sigma: row-wise surface divergence of the ambient matrix field sigma(X)
    divS_sigma = sp.Matrix(
        [sum((surf_grad_row(sigma[i, j]))[0, j] for j in range(3)) for i in range(3)]
    )
    H = -G_of(nu).trace()                   # mean curvature, sign H = -div_S nu
    B = -G_of(nu)                           # shape operator B = -grad_S nu
    grad_p = surf_grad_row(p).T
    f = u - (2 / Re) * divS_sigma + grad_p + p * H * nu
    return dict(u=u, u_T=u_T, u_n=u_n, p=p, G=G, sigma=sigma, g=div_P, divS_sigma=divS_sigma,
                H=H, B=B, f=f)


# ---- reference closed forms, copied verbatim from manufactured-sphere.md section 3 ----
REF_A = """
u0 = d*x0 - 3*x0**3*x1 + x0**2*x2 + x0*x1**2 + 2*x0*x1 - x0*x2**2 + x1
u1 = d*x1 - 3*x0**2*x1**2 - x0**2*x1 + x0**2 + x0*x1*x2 - x0 + x1*x2**2
u2 = d*x2 - 3*x0**2*x1*x2 + x0**2*x2 + x0*x2**2 - x1**2*x2
p  = c + x0*x1 + x2**3
g  = 2*d - 12*x0**2*x1 + 2*x0*x2 + 2*x1
f0 = (-2*c*x0 + d*x0 - 3*x0**3*x1 - 4*x0**2*x1 + x0**2*x2 + x0*x1**2 + 2*x0*x1 - 5*x0*x2**3 - x0*x2**2 + 2*x1) + (4*d*x0 - 90*x0**3*x1 + 10*x0**3 + 8*x0**2*x2 + 20*x0*x1**2 + 52*x0*x1 - 10*x0 - 2*x2)/Re
f1 = (-2*c*x1 + d*x1 - 3*x0**2*x1**2 - x0**2*x1 + x0**2 - 4*x0*x1**2 + x0*x1*x2 - 5*x1*x2**3 + x1*x2**2) + (4*d*x1 - 90*x0**2*x1**2 - 20*x0**2*x1 + 22*x0**2 + 8*x0*x1*x2 - 10*x1**3 + 8*x1**2 + 10*x1 - 4)/Re
f2 = (-2*c*x2 + d*x2 - 3*x0**2*x1*x2 + x0**2*x2 - 4*x0*x1*x2 + x0*x2**2 - x1**2*x2 - 5*x2**4 + 3*x2**2) + (4*d*x2 - 90*x0**2*x1*x2 + 20*x0**2*x2 + 8*x0*x2**2 - 2*x0 + 8*x1*x2 + 10*x2**3 - 10*x2)/Re
"""
REF_B = """
u0 = 3*x0**3*x1 + x0*x1**2 + x0*x1 - x0*x2**2 + x1
u1 = 3*x0**2*x1**2 - x0**2*x1 + x0**2 - x0 - x1**2 + x1*x2**2
u2 = 3*x0**2*x1*x2 + x0**2*x2 - x1**2*x2 - x1*x2
p  = c + x0*x1 + x2**3
g  = 0
f0 = (-2*c*x0 + 3*x0**3*x1 - 4*x0**2*x1 + x0*x1**2 + x0*x1 - 5*x0*x2**3 - x0*x2**2 + 2*x1) + (-30*x0**3*x1 + 10*x0**3 + 20*x0*x1**2 + 22*x0*x1 - 10*x0)/Re
f1 = (-2*c*x1 + 3*x0**2*x1**2 - x0**2*x1 + x0**2 - 4*x0*x1**2 - x1**2 - 5*x1*x2**3 + x1*x2**2) + (-30*x0**2*x1**2 - 20*x0**2*x1 + 10*x0**2 - 10*x1**3 + 2*x1**2 + 10*x1 - 2)/Re
f2 = (-2*c*x2 + 3*x0**2*x1*x2 + x0**2*x2 - 4*x0*x1*x2 - x1**2*x2 - x1*x2 - 5*x2**4 + 3*x2**2) + (-30*x0**2*x1*x2 + 10*x0**2*x2 - 10*x1**2*x2 + 2*x1*x2)/Re
"""


def parse_ref(text):
    env = dict(x0=x0, x1=x1, x2=x2, Re=Re, c=c, d=d)
    out = {}
    for line in text.strip().splitlines():
        k, v = line.split("=", 1)
        out[k.strip()] = sp.sympify(v.strip(), locals=env)
    return out


def on_s_re(expr):
    """on_s for expressions rational in Re: multiply out Re, reduce numerator."""
    e = sp.together(sp.expand(sp.sympify(expr).subs(rho, 1).subs(dict(zip(X, x)))))
    num, den = sp.fraction(e)
    return on_s(num) / den


def split_re(expr):
    """(Re-independent part, coefficient of 1/Re) of a polynomial in 1/Re of degree 1, on S."""
    e = sp.expand(sp.sympify(expr).subs(rho, 1).subs(dict(zip(X, x))))
    e = e.subs(Re, 1 / sp.Symbol("iRe"))
    iRe = sp.Symbol("iRe")
    e = sp.expand(e)
    a0 = on_s(e.coeff(iRe, 0))
    a1 = on_s(e.coeff(iRe, 1))
    assert sp.expand(e - e.coeff(iRe, 0) - iRe * e.coeff(iRe, 1)) == 0
    return a0, a1


def sphere_integral(expr):
    """Exact integral over the unit sphere of a polynomial in x0, x1, x2."""
    poly = sp.Poly(sp.expand(expr), x0, x1, x2)
    total = sp.Integer(0)
    for (a, b, cc), coef in poly.terms():
        if a % 2 or b % 2 or cc % 2:
            continue
        total += coef * 2 * sp.gamma(sp.Rational(a + 1, 2)) * sp.gamma(sp.Rational(b + 1, 2)) \
            * sp.gamma(sp.Rational(cc + 1, 2)) / sp.gamma(sp.Rational(a + b + cc + 3, 2))
    return sp.simplify(total)


ok = True


def check(name, cond):
    global ok
    print(f"  [{'ok' if cond else 'FAIL'}] {name}")
    ok = ok and bool(cond)


def run_variant(label, u_n_of_y, ref_text):
    print(f"=== variant {label} ===")
    s = build(u_n_of_y, lambda y0, y1, y2: y0 * y1 + y2**3 + c)
    ref = parse_ref(ref_text)
    check("H = -2", on_s(s["H"]) == -2)
    check("B = -P", all(on_s(s["B"][i, j] + P[i, j]) == 0 for i in range(3) for j in range(3)))
    G = s["G"].applyfunc(on_s)
    check("G(u) nu = 0", all(on_s((G * sp.Matrix(x))[i]) == 0 for i in range(3)))
    u = [on_s(s["u"][i]) for i in range(3)]
    for i in range(3):
        check(f"u{i} == reference", on_s(u[i] - ref[f"u{i}"]) == 0)
    p = on_s(s["p"])
    check("p == reference", on_s(p - ref["p"]) == 0)
    g = on_s(s["g"])
    check("g == reference", on_s(g - ref["g"]) == 0)
    check("g == tr G", on_s(g - G.trace()) == 0)
    f_parts = []
    for i in range(3):
        a0, a1 = split_re(s["f"][i])
        r0, r1 = split_re(ref[f"f{i}"])
        check(f"f{i} (Re-free part) == reference", on_s(a0 - r0) == 0)
        check(f"f{i} (1/Re part)    == reference", on_s(a1 - r1) == 0)
        f_parts.append((a0, a1))
    # normal-part identities
    sig = s["sigma"]
    sig_B = sum(sig[i, j] * s["B"][i, j] for i in range(3) for j in range(3))
    nu_div = sum(nu[i] * s["divS_sigma"][i] for i in range(3))
    check("nu . div_S sigma = sigma : B", on_s(nu_div - sig_B) == 0)
    check("sigma : B = -div_P u (unit sphere)", on_s(sig_B + s["g"]) == 0)
    nf = sum(x[i] * (f_parts[i][0] + f_parts[i][1] / Re) for i in range(3))
    un = on_s(s["u_n"])
    check("nu . f = u_n + (2/Re) g - 2 p", on_s_re(nf - (un + 2 / Re * g - 2 * p)) == 0)
    # norms
    uu = sphere_integral(on_s(sum(ui**2 for ui in u)))
    pp = sphere_integral(on_s(p**2))
    ig = sphere_integral(g)
    print(f"  ||u||^2 = {sp.factor(uu)},  ||p||^2 = {sp.factor(pp)},  int g = {sp.factor(ig)},"
          f"  int p = {sp.factor(sphere_integral(p))}")
    for cv, dv in [(0, 0), (1, 1)]:
        nu_ = sp.sqrt(uu.subs({c: cv, d: dv}))
        np_ = sp.sqrt(pp.subs({c: cv, d: dv}))
        print(f"  c={cv}, d={dv}: ||u|| = {sp.nsimplify(nu_)} = {sp.N(nu_, 16)},"
              f"  ||p|| = {sp.N(np_, 16)},  int g = {sp.N(ig.subs(d, dv), 17)}")
    return dict(u=u, p=p, g=g, G=G, f=f_parts)


A = run_variant("A", lambda y0, y1, y2: y0 * y2 + d, REF_A)
run_variant("B", lambda y0, y1, y2: 6 * y0**2 * y1 - y1, REF_B)

if "--print" in sys.argv:
    print("=== variant A closed forms on S (for src/verify/manufactured.rs) ===")
    print("g =", A["g"])
    for i in range(3):
        print(f"f{i} = ({A['f'][i][0]}) + ({A['f'][i][1]})/Re")
    for i in range(3):
        for j in range(3):
            print(f"G[{i}][{j}] =", A["G"][i, j])

print("ALL OK" if ok else "SOME CHECKS FAILED")
sys.exit(0 if ok else 1)
