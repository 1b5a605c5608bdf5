//! The time-step element kernel of method §5 (CPU twin of `shaders/element_step.wgsl`) and
//! the per-element layout of its local entries (the entry order itself is the table in
//! [`super::layout`]).

use super::pattern::Pattern;
use super::scalar::DegenerateElement;
use crate::fe::geometry::{dot, point_geometry, ReferenceElement, Vec3};
use crate::mesh::Surface;

pub use super::layout::{field, FIELDS, PAIR_ENTRIES, PRESSURE_ENTRIES};
use super::layout::{pair, pressure, PressureEntry, PAIR_TABLE, PRESSURE_TABLE};

/// The per-element layout of local entries.
#[derive(Clone, Debug)]
pub struct StepLayout {
    /// P_k nodes per element.
    pub nl: usize,
    /// P_{k−1} nodes per element.
    pub np: usize,
}

impl StepLayout {
    /// Layout for a reference element.
    pub fn new(re: &ReferenceElement) -> Self {
        Self {
            nl: re.n_nodes(),
            np: re.n_pressure_nodes(),
        }
    }

    /// Local entries per element.
    pub fn len(&self) -> usize {
        self.nl * self.nl * PAIR_ENTRIES + self.nl * self.np * PRESSURE_ENTRIES
    }

    /// True if there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Local unknowns per element (7 per P_k node + pressure nodes).
    pub fn local_dofs(&self) -> usize {
        FIELDS * self.nl + self.np
    }

    /// (row, column) local unknown of local entry `l`.
    pub fn entry(&self, l: usize) -> (usize, usize) {
        let pairs = self.nl * self.nl * PAIR_ENTRIES;
        if l < pairs {
            let pair = l / PAIR_ENTRIES;
            let (a, b) = (pair / self.nl, pair % self.nl);
            let (fr, fc) = PAIR_TABLE[l % PAIR_ENTRIES].fields();
            (FIELDS * a + fr, FIELDS * b + fc)
        } else {
            let m = l - pairs;
            let pair = m / PRESSURE_ENTRIES;
            let (a, c) = (pair / self.np, pair % self.np);
            let p = FIELDS * self.nl + c;
            match PRESSURE_TABLE[m % PRESSURE_ENTRIES] {
                PressureEntry::Up(i) => (FIELDS * a + field::U + i, p),
                PressureEntry::Pu(i) => (p, FIELDS * a + field::U + i),
            }
        }
    }

    /// Global unknown of local unknown `d` in element `e`.
    pub fn global_dof(&self, surface: &Surface, e: usize, d: usize) -> usize {
        if d < FIELDS * self.nl {
            FIELDS * surface.velocity.cell(e)[d / FIELDS] + d % FIELDS
        } else {
            FIELDS * surface.velocity.n_nodes + surface.pressure.cell(e)[d - FIELDS * self.nl]
        }
    }

    /// The global pattern of the step matrix with its scatter map.
    pub fn pattern(&self, surface: &Surface) -> Pattern {
        let n = FIELDS * surface.velocity.n_nodes + surface.pressure.n_nodes;
        Pattern::build(n, surface.n_cells(), self.len(), |e, l| {
            let (r, c) = self.entry(l);
            (
                self.global_dof(surface, e, r),
                self.global_dof(surface, e, c),
            )
        })
    }
}

/// Scalar parameters of the step kernel.
#[derive(Clone, Copy, Debug)]
pub struct KernelParams {
    /// Time step τ.
    pub tau: f64,
    /// Reynolds number Re.
    pub re: f64,
    /// Bending capillary number Be.
    pub be: f64,
    /// Whether the convection term (G(u) v^n, φ) is assembled (skipped when v^n ≡ 0).
    pub convection: bool,
    /// 1/D for the rate form of the BGN redistribution (`--mesh-diffusivity D`): adds
    /// (1/(Dτ)) (Y − τ (u^n·ν) ν, Z) to (K), so the nodes move with the normal velocity and
    /// relax tangentially towards BGN equilibrium at a rate per unit time. 0 is the paper's
    /// (K) (D = ∞).
    pub mesh_drag: f64,
}

/// Per-element output: matrix entries (layout order), load for λ = 0 and the λ load b_λ.
pub struct ElementOutput<'a> {
    /// `layout.len()` matrix entries.
    pub matrix: &'a mut [f64],
    /// `layout.local_dofs()` right-hand side entries (λ = 0).
    pub rhs: &'a mut [f64],
    /// `layout.local_dofs()` entries of b_λ = (−τ(ν, φ), 0, 0, 0).
    pub rhs_lambda: &'a mut [f64],
}

/// Evaluates the element matrix and loads of method §5 on one curved element.
///
/// `nodes`: X^n at the element's P_k nodes; `u`: u^n there; `v`: v^n = u^n − Y^n/τ there.
pub fn step_element(
    re: &ReferenceElement,
    layout: &StepLayout,
    p: &KernelParams,
    element: usize,
    nodes: &[Vec3],
    u: &[Vec3],
    v: &[Vec3],
    out: ElementOutput<'_>,
) -> Result<(), DegenerateElement> {
    let (nl, np) = (layout.nl, layout.np);
    out.matrix.iter_mut().for_each(|x| *x = 0.0);
    out.rhs.iter_mut().for_each(|x| *x = 0.0);
    out.rhs_lambda.iter_mut().for_each(|x| *x = 0.0);
    let tau = p.tau;
    let visc = tau / p.re; // (2τ/Re)·½
    let bend = tau / p.be;
    let drag = p.mesh_drag / tau;
    let pbase = nl * nl * PAIR_ENTRIES;
    let mut bg = vec![[0.0; 3]; nl];
    for (q, ev) in re.evals.iter().enumerate() {
        let g =
            point_geometry(ev, nodes, re.quad.weights[q]).ok_or(DegenerateElement { element })?;
        let phi = &ev.values;
        let da = g.da;
        let nu = g.normal;
        let pr = &g.projection;
        let bm = &g.shape_operator;
        // Fields at the point.
        let mut uq = [0.0; 3];
        let mut vq = [0.0; 3];
        for a in 0..nl {
            for c in 0..3 {
                uq[c] += phi[a] * u[a][c];
                vq[c] += phi[a] * v[a][c];
            }
        }
        let un = dot(uq, nu);
        for b in 0..nl {
            let gb = g.grads[b];
            for i in 0..3 {
                bg[b][i] = bm[i][0] * gb[0] + bm[i][1] * gb[1] + bm[i][2] * gb[2];
            }
        }
        for a in 0..nl {
            let ga = g.grads[a];
            let pa = phi[a] * da;
            for b in 0..nl {
                let gb = g.grads[b];
                let m = pa * phi[b];
                let s = dot(ga, gb) * da;
                let conv = if p.convection { pa * dot(gb, vq) } else { 0.0 };
                let e =
                    &mut out.matrix[(a * nl + b) * PAIR_ENTRIES..(a * nl + b + 1) * PAIR_ENTRIES];
                for i in 0..3 {
                    for j in 0..3 {
                        let mut val = visc * (pr[i][j] * s + gb[i] * ga[j] * da);
                        if i == j {
                            val += m + tau * conv;
                        }
                        e[pair::UU[i][j]] += val;
                    }
                    // −(τ/Be)[(∇_S H, ∇_S(ν·φ)) − (β H ν, φ)], ∇_S(ν·e_i φ_a) = ν_i ∇φ_a − φ_a B e_i.
                    e[pair::UH[i]] -= bend * (nu[i] * s - pa * bg[b][i] - g.beta * m * nu[i]);
                    // (N): (Y·ν, h) − τ(u·ν, h).
                    e[pair::HU[i]] -= tau * m * nu[i];
                    e[pair::HY[i]] += m * nu[i];
                    // (K): (H ν_i, Z_i) + (∇_S Y_i, ∇_S Z_i) [+ (1/(Dτ)) (Y_i, Z_i)].
                    e[pair::YH[i]] += m * nu[i];
                    e[pair::YY[i]] += s + drag * m;
                }
            }
            for c in 0..np {
                let psi = re.pressure_values[q][c] * da;
                let e = &mut out.matrix[pbase + (a * np + c) * PRESSURE_ENTRIES..];
                for i in 0..3 {
                    e[pressure::UP[i]] -= tau * psi * ga[i];
                    e[pressure::PU[i]] += psi * ga[i];
                }
            }
            for i in 0..3 {
                out.rhs[FIELDS * a + i] += pa * uq[i];
                out.rhs_lambda[FIELDS * a + i] -= tau * pa * nu[i];
                // (K) right-hand side −(∇_S X^n_i, ∇_S Z_i): ∇_S X_i = P e_i exactly on the
                // discrete surface, so the load is −(∇_S φ_a)_i.
                // Rate form: + (1/D) ((u^n·ν) ν_i, Z_i).
                out.rhs[FIELDS * a + field::Y + i] += p.mesh_drag * pa * un * nu[i] - ga[i] * da;
            }
        }
    }
    Ok(())
}
