//! Compressed-sparse-column patterns assembled from triplets, for Clarabel's QP data.
use clarabel::algebra::CscMatrix;

/// A fixed CSC sparsity pattern built once from `(row, col)` triplets (duplicates allowed;
/// their values are summed), so that each iteration only scatters values.
#[derive(Debug, Clone)]
pub struct CscPattern {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    /// Position in `nzval` of each input triplet.
    map: Vec<usize>,
}

impl CscPattern {
    /// Pattern of an `m x n` matrix with the given structural entries.
    pub fn new(m: usize, n: usize, entries: &[(usize, usize)]) -> Self {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_unstable_by_key(|&i| (entries[i].1, entries[i].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(entries.len());
        let mut map = vec![0usize; entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &i in &order {
            let (r, c) = entries[i];
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            map[i] = rowval.len() - 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        Self {
            m,
            n,
            colptr,
            rowval,
            map,
        }
    }

    /// The matrix with the triplet values `values` (in the order of the input entries).
    pub fn matrix(&self, values: &[f64]) -> CscMatrix<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (k, &v) in values.iter().enumerate() {
            nz[self.map[k]] += v;
        }
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

/// `y += A' x` for a CSC matrix.
pub fn add_transpose_times(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for (j, yj) in y.iter_mut().enumerate().take(a.n) {
        let mut s = 0.0;
        for k in a.colptr[j]..a.colptr[j + 1] {
            s += a.nzval[k] * x[a.rowval[k]];
        }
        *yj += s;
    }
}

/// `y += A x` for a CSC matrix.
pub fn add_times(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for (j, &xj) in x.iter().enumerate().take(a.n) {
        for k in a.colptr[j]..a.colptr[j + 1] {
            y[a.rowval[k]] += a.nzval[k] * xj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_are_summed_and_products_match_dense() {
        let entries = [(0, 0), (1, 2), (0, 0), (2, 1), (1, 0)];
        let p = CscPattern::new(3, 3, &entries);
        assert_eq!(p.rowval.len(), 4);
        let a = p.matrix(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        // dense: [[4,0,0],[5,0,2],[0,4,0]]
        let mut y = vec![0.0; 3];
        add_times(&a, &[1.0, 2.0, 3.0], &mut y);
        assert_eq!(y, vec![4.0, 11.0, 8.0]);
        let mut z = vec![0.0; 3];
        add_transpose_times(&a, &[1.0, 2.0, 3.0], &mut z);
        assert_eq!(z, vec![14.0, 12.0, 4.0]);
    }
}
