//! The m×m solve of α u = v: factorised once (when α is set), applied per sample without
//! allocation. m is small (<= 16), so an LU with partial pivoting in a flat Vec is all we need.

use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;

/// Largest accepted 1-norm condition number of α.
pub const MAX_CONDITION: f64 = 1e10;

/// LU factors of α (row-major, with the row permutation) and its condition number.
#[derive(Clone, Debug, PartialEq)]
pub struct Factored {
    m: usize,
    lu: Vec<f64>,
    perm: Vec<usize>,
    condition: f64,
}

impl Factored {
    /// Factorise α given by rows; refuses a singular or ill-conditioned matrix with the reason.
    pub fn new(rows: &[Vec<f64>]) -> Result<Self, String> {
        let m = rows.len();
        let mut f = Factored {
            m,
            lu: vec![0.0; m * m],
            perm: vec![0; m],
            condition: 0.0,
        };
        let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        f.refactor(&flat)?;
        Ok(f)
    }

    /// Re-factorise in place from a row-major m×m matrix, without allocating.
    pub fn refactor(&mut self, a: &[f64]) -> Result<(), String> {
        let m = self.m;
        if a.len() != m * m || a.iter().any(|v| !v.is_finite()) {
            return Err(String::from("must be a finite m×m matrix"));
        }
        let norm_a = one_norm(a, m);
        let mut lu = core::mem::take(&mut self.lu);
        lu.copy_from_slice(a);
        for (i, p) in self.perm.iter_mut().enumerate() {
            *p = i;
        }
        for k in 0..m {
            let (mut piv, mut best) = (k, lu[k * m + k].abs());
            for r in k + 1..m {
                if lu[r * m + k].abs() > best {
                    piv = r;
                    best = lu[r * m + k].abs();
                }
            }
            if best == 0.0 || best <= 1e-300 {
                self.lu = lu;
                return Err(String::from(
                    "is singular: the ultra-local model cannot be solved for u",
                ));
            }
            if piv != k {
                for c in 0..m {
                    lu.swap(k * m + c, piv * m + c);
                }
                self.perm.swap(k, piv);
            }
            for r in k + 1..m {
                let f = lu[r * m + k] / lu[k * m + k];
                lu[r * m + k] = f;
                for c in k + 1..m {
                    lu[r * m + c] -= f * lu[k * m + c];
                }
            }
        }
        self.lu = lu;
        // ‖α⁻¹‖₁ from the columns of the inverse, solved one by one (m is small).
        let mut norm_inv = 0.0f64;
        let mut out = [0.0; 16];
        for j in 0..m {
            self.inverse_column(j, &mut out[..m]);
            norm_inv = norm_inv.max(out[..m].iter().map(|v| v.abs()).sum());
        }
        self.condition = norm_a * norm_inv;
        if !(self.condition.is_finite() && self.condition <= MAX_CONDITION) {
            return Err(format!(
                "is ill-conditioned (1-norm condition number {:.3e} > {MAX_CONDITION:.0e}): u would amplify noise without bound",
                self.condition
            ));
        }
        Ok(())
    }

    /// Column j of α⁻¹ into `out` (length m; no allocation).
    pub fn inverse_column(&self, j: usize, out: &mut [f64]) {
        let mut col = [0.0; 16];
        col[j] = 1.0;
        self.solve(&col[..self.m], out);
    }

    /// Solve α x = b into `x` (no allocation).
    pub fn solve(&self, b: &[f64], x: &mut [f64]) {
        let m = self.m;
        for i in 0..m {
            let mut s = b[self.perm[i]];
            for k in 0..i {
                s -= self.lu[i * m + k] * x[k];
            }
            x[i] = s;
        }
        for i in (0..m).rev() {
            let mut s = x[i];
            for k in i + 1..m {
                s -= self.lu[i * m + k] * x[k];
            }
            x[i] = s / self.lu[i * m + i];
        }
    }

    /// 1-norm condition number of α.
    pub fn condition(&self) -> f64 {
        self.condition
    }
}

fn one_norm(a: &[f64], m: usize) -> f64 {
    (0..m)
        .map(|c| (0..m).map(|r| a[r * m + c].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_refuses() {
        let f = Factored::new(&[vec![0.0, 2.0], vec![3.0, 1.0]]).unwrap();
        let mut x = [0.0; 2];
        f.solve(&[4.0, 5.0], &mut x);
        assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15);
        assert!(Factored::new(&[vec![1.0, 2.0], vec![2.0, 4.0]])
            .unwrap_err()
            .contains("singular"));
        assert!(Factored::new(&[vec![1.0, 1.0], vec![1.0, 1.0 + 1e-13]])
            .unwrap_err()
            .contains("ill-conditioned"));
    }
}
