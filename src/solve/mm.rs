//! Matrix Market export of a step matrix (coordinate real general) and of vectors (array
//! real general), for study with outside tools.

use super::SolveError;
use faer::sparse::SymbolicSparseColMatRef;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SolveError + '_ {
    move |source| SolveError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes the matrix with this CSC `structure` and `values` (one per stored entry, in CSC
/// order) as `%%MatrixMarket matrix coordinate real general`, 1-based, column by column.
/// Values are written with 17 significant digits, so they read back exactly.
pub fn write_matrix_market(
    path: impl AsRef<Path>,
    structure: SymbolicSparseColMatRef<'_, usize>,
    values: &[f64],
) -> Result<(), SolveError> {
    let path = path.as_ref();
    let e = io_err(path);
    let (m, n) = (structure.nrows(), structure.ncols());
    let nnz = structure.compute_nnz();
    super::check_values(values.len(), nnz)?;
    let mut w = BufWriter::new(File::create(path).map_err(&e)?);
    writeln!(w, "%%MatrixMarket matrix coordinate real general").map_err(&e)?;
    writeln!(w, "% written by fds-gpu").map_err(&e)?;
    writeln!(w, "{m} {n} {nnz}").map_err(&e)?;
    let cp = structure.col_ptr();
    let ri = structure.row_idx();
    for j in 0..n {
        for k in cp[j]..cp[j + 1] {
            writeln!(w, "{} {} {:.16e}", ri[k] + 1, j + 1, values[k]).map_err(&e)?;
        }
    }
    w.flush().map_err(&e)
}

/// Writes a vector as `%%MatrixMarket matrix array real general` (len × 1).
pub fn write_vector_mm(path: impl AsRef<Path>, values: &[f64]) -> Result<(), SolveError> {
    let path = path.as_ref();
    let e = io_err(path);
    let mut w = BufWriter::new(File::create(path).map_err(&e)?);
    writeln!(w, "%%MatrixMarket matrix array real general").map_err(&e)?;
    writeln!(w, "% written by fds-gpu").map_err(&e)?;
    writeln!(w, "{} 1", values.len()).map_err(&e)?;
    for v in values {
        writeln!(w, "{v:.16e}").map_err(&e)?;
    }
    w.flush().map_err(&e)
}
