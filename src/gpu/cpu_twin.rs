//! The CPU twin of [`GpuAssembler`](super::GpuAssembler) with the same call shape: the
//! element loop of `Stepper::assemble` (rayon over elements, `step_element` per element)
//! behind `assemble(nodes, u, v, params)` and the same accessors. Reference for the
//! GPU-vs-CPU tests and the kernel benchmark; runs in the calling rayon pool.

use crate::assembly::scalar::DegenerateElement;
use crate::assembly::step::{step_element, ElementOutput, KernelParams, StepLayout};
use crate::fe::geometry::{ReferenceElement, Vec3};
use rayon::prelude::*;

/// CPU evaluation of all element matrices and loads into reused arrays.
pub struct CpuTwinAssembler {
    re: ReferenceElement,
    layout: StepLayout,
    cells: Vec<usize>,
    elem_mat: Vec<f64>,
    elem_rhs: Vec<f64>,
    elem_rhs_l: Vec<f64>,
}

impl CpuTwinAssembler {
    /// Same arguments as [`GpuAssembler::new`](super::GpuAssembler::new), minus context
    /// and precision (always f64).
    pub fn new(re: &ReferenceElement, cells: &[usize]) -> Self {
        let layout = StepLayout::new(re);
        let ne = cells.len() / re.n_nodes();
        Self {
            elem_mat: vec![0.0; ne * layout.len()],
            elem_rhs: vec![0.0; ne * layout.local_dofs()],
            elem_rhs_l: vec![0.0; ne * layout.local_dofs()],
            re: re.clone(),
            layout,
            cells: cells.to_vec(),
        }
    }

    /// Evaluates all elements (in the current rayon pool).
    pub fn assemble(
        &mut self,
        nodes: &[Vec3],
        u: &[Vec3],
        v: &[Vec3],
        params: KernelParams,
    ) -> Result<(), DegenerateElement> {
        let (lm, ld, nl) = (self.layout.len(), self.layout.local_dofs(), self.layout.nl);
        let (re, layout, cells) = (&self.re, &self.layout, &self.cells);
        self.elem_mat
            .par_chunks_mut(lm)
            .zip(self.elem_rhs.par_chunks_mut(ld))
            .zip(self.elem_rhs_l.par_chunks_mut(ld))
            .enumerate()
            .try_for_each_init(
                || (Vec::new(), Vec::new(), Vec::new()),
                |(xs, us, vs), (e, ((m, r), rl))| {
                    let cell = &cells[e * nl..(e + 1) * nl];
                    xs.clear();
                    us.clear();
                    vs.clear();
                    xs.extend(cell.iter().map(|&g| nodes[g]));
                    us.extend(cell.iter().map(|&g| u[g]));
                    vs.extend(cell.iter().map(|&g| v[g]));
                    step_element(
                        re,
                        layout,
                        &params,
                        e,
                        xs,
                        us,
                        vs,
                        ElementOutput {
                            matrix: m,
                            rhs: r,
                            rhs_lambda: rl,
                        },
                    )
                },
            )
    }

    /// Element matrices (`n_elements × StepLayout::len()`).
    pub fn element_matrix(&self) -> &[f64] {
        &self.elem_mat
    }

    /// Element loads for λ = 0.
    pub fn element_rhs(&self) -> &[f64] {
        &self.elem_rhs
    }

    /// Element loads b_λ.
    pub fn element_rhs_lambda(&self) -> &[f64] {
        &self.elem_rhs_l
    }
}
