//! Sparse linear solves of the Newton systems `K du = r` with faer.
//!
//! Symmetric tangents: sparse Cholesky (LLᵀ, lower triangle); if it meets a
//! non-positive pivot (a tangent that lost positive definiteness) the solve
//! falls back to LU. Non-symmetric tangents: sparse LU with partial
//! pivoting. The symbolic analyses (orderings, elimination trees) are
//! computed once per pattern and reused. A Jacobi-preconditioned conjugate
//! gradient is the fallback for symmetric systems too large for a direct
//! factorisation (or when asked for).

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, Lu, SymbolicLlt, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use super::assembly::Pattern;

/// Above this many dofs `Auto` tries conjugate gradients first for
/// symmetric tangents (3D sparse Cholesky fill grows fast: at 108k hex8
/// dofs one factorisation took 54–76 s and 2.2 GB on this 2-core machine,
/// CG 14 s and 0.25 GB) and falls back to the direct solver if CG stalls.
pub const AUTO_CG_DOFS: usize = 50_000;

/// Which linear solver to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolverKind {
    /// Direct (Cholesky / LU) up to [`AUTO_CG_DOFS`] dofs; above, conjugate
    /// gradients first for symmetric tangents; CG also if a Cholesky
    /// factorisation runs out of memory.
    #[default]
    Auto,
    /// Always direct.
    Direct,
    /// Always conjugate gradient (symmetric tangents only; LU otherwise).
    Cg,
}

/// The method that produced a solution (reported in `convergence.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveMethod {
    Cholesky,
    Lu,
    Cg,
}

impl SolveMethod {
    pub fn name(self) -> &'static str {
        match self {
            SolveMethod::Cholesky => "cholesky",
            SolveMethod::Lu => "lu",
            SolveMethod::Cg => "cg",
        }
    }
}

/// Reusable linear solver state for one sparse pattern.
#[derive(Default)]
pub struct LinearSolver {
    pub kind: LinearSolverKind,
    llt: Option<SymbolicLlt<usize>>,
    lu: Option<SymbolicLu<usize>>,
    /// Relative residual tolerance and iteration cap of CG.
    pub cg_tolerance: f64,
    pub cg_max_iterations: usize,
}

impl LinearSolver {
    pub fn new(kind: LinearSolverKind) -> Self {
        LinearSolver {
            kind,
            llt: None,
            lu: None,
            cg_tolerance: 1e-12,
            cg_max_iterations: 20_000,
        }
    }

    /// Solve `K x = rhs` (K given by `pattern` and `values`). `x` is
    /// overwritten.
    pub fn solve(
        &mut self,
        pattern: &Pattern,
        values: &[f64],
        symmetric: bool,
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<SolveMethod, String> {
        let n = pattern.n_dof;
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let mat = SparseColMatRef::new(sym, values);
        if symmetric && self.kind == LinearSolverKind::Cg {
            return self.cg(pattern, values, rhs, x).map(|_| SolveMethod::Cg);
        }
        if symmetric
            && self.kind == LinearSolverKind::Auto
            && n > AUTO_CG_DOFS
            && self.cg(pattern, values, rhs, x).is_ok()
        {
            return Ok(SolveMethod::Cg);
        }
        x.copy_from_slice(rhs);
        if symmetric {
            if self.llt.is_none() {
                self.llt = Some(
                    SymbolicLlt::try_new(sym, Side::Lower)
                        .map_err(|e| format!("symbolic Cholesky: {e:?}"))?,
                );
            }
            let symbolic = self.llt.clone().ok_or("no symbolic Cholesky")?;
            match Llt::try_new_with_symbolic(symbolic, mat, Side::Lower) {
                Ok(llt) => {
                    llt.solve_in_place(MatMut::from_column_major_slice_mut(x, n, 1));
                    return Ok(SolveMethod::Cholesky);
                }
                Err(faer::sparse::linalg::LltError::Generic(
                    faer::sparse::FaerError::OutOfMemory,
                )) if self.kind == LinearSolverKind::Auto => {
                    return self.cg(pattern, values, rhs, x).map(|_| SolveMethod::Cg);
                }
                Err(_) => {} // not positive definite: LU below
            }
        }
        if self.lu.is_none() {
            self.lu = Some(SymbolicLu::try_new(sym).map_err(|e| format!("symbolic LU: {e:?}"))?);
        }
        let symbolic = self.lu.clone().ok_or("no symbolic LU")?;
        let lu = Lu::try_new_with_symbolic(symbolic, mat).map_err(|e| {
            format!("sparse LU failed (singular stiffness: missing supports?): {e:?}")
        })?;
        x.copy_from_slice(rhs);
        lu.solve_in_place(MatMut::from_column_major_slice_mut(x, n, 1));
        if x.iter().any(|v| !v.is_finite()) {
            return Err("LU solve produced non-finite values: the stiffness is singular (missing supports, rigid-body modes?)".to_owned());
        }
        Ok(SolveMethod::Lu)
    }

    /// Jacobi-preconditioned conjugate gradient from x = 0.
    fn cg(
        &self,
        pattern: &Pattern,
        values: &[f64],
        rhs: &[f64],
        x: &mut [f64],
    ) -> Result<usize, String> {
        let n = pattern.n_dof;
        let mut inv_diag = vec![0.0; n];
        for (d, v) in inv_diag.iter_mut().enumerate() {
            let a = values[pattern.diagonal_slot(d)];
            *v = if a > 0.0 { 1.0 / a } else { 1.0 };
        }
        let matvec = |p: &[f64], out: &mut [f64]| {
            out.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..n {
                let pj = p[j];
                for k in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                    out[pattern.row_idx[k]] += values[k] * pj;
                }
            }
        };
        x.iter_mut().for_each(|v| *v = 0.0);
        let mut r = rhs.to_vec();
        let mut z: Vec<f64> = r.iter().zip(&inv_diag).map(|(a, b)| a * b).collect();
        let mut p = z.clone();
        let mut q = vec![0.0; n];
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let r0 = dot(&r, &r).sqrt();
        if r0 == 0.0 {
            return Ok(0);
        }
        let mut rz = dot(&r, &z);
        for it in 0..self.cg_max_iterations {
            matvec(&p, &mut q);
            let alpha = rz / dot(&p, &q);
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
            }
            if dot(&r, &r).sqrt() <= self.cg_tolerance * r0 {
                return Ok(it + 1);
            }
            for i in 0..n {
                z[i] = r[i] * inv_diag[i];
            }
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        Err(format!(
            "conjugate gradient did not reach {:e} in {} iterations",
            self.cg_tolerance, self.cg_max_iterations
        ))
    }
}
