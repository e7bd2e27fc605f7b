//! The little linear algebra the evaluation needs, in f64: the cyclic Jacobi eigensolver
//! for small symmetric matrices (3 × 3 covariances for normals and surface variation, the
//! 4 × 4 matrix of Horn's quaternion method for ICP), rigid motions and their angles.

/// Eigenvalues (ascending) and eigenvectors of a symmetric N × N matrix by cyclic Jacobi
/// rotations; `vectors[j]` is the unit eigenvector of `values[j]`. Converges quadratically;
/// stops when the off-diagonal part is below 1e-30 of the matrix's norm or after 64 sweeps.
pub fn sym_eigen<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let norm2: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _ in 0..64 {
        let off: f64 = (0..N)
            .flat_map(|p| (0..N).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off <= 1e-30 * norm2 || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                rotate(&mut a, &mut v, p, q);
            }
        }
    }
    let mut idx: [usize; N] = std::array::from_fn(|i| i);
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    // v holds eigenvectors as columns: vectors[j][r] = v[r][idx[j]].
    (
        std::array::from_fn(|j| a[idx[j]][idx[j]]),
        std::array::from_fn(|j| std::array::from_fn(|r| v[r][idx[j]])),
    )
}

/// One Jacobi rotation zeroing a[p][q] (Numerical Recipes' stable form).
fn rotate<const N: usize>(a: &mut [[f64; N]; N], v: &mut [[f64; N]; N], p: usize, q: usize) {
    if a[p][q] == 0.0 {
        return;
    }
    let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
    let t = if theta == 0.0 { 1.0 } else { t };
    let c = 1.0 / (t * t + 1.0).sqrt();
    let s = t * c;
    for row in a.iter_mut() {
        let (akp, akq) = (row[p], row[q]);
        row[p] = c * akp - s * akq;
        row[q] = s * akp + c * akq;
    }
    let (rp, rq) = (a[p], a[q]);
    a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
    a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
    for row in v.iter_mut() {
        let (vkp, vkq) = (row[p], row[q]);
        row[p] = c * vkp - s * vkq;
        row[q] = s * vkp + c * vkq;
    }
}

/// A 3 × 3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// A rigid motion x -> R x + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// The rotation.
    pub rotation: Mat3,
    /// The translation.
    pub translation: [f64; 3],
}

impl Rigid {
    /// The identity.
    pub const IDENTITY: Self = Self {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// R x + t.
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let r = mat_vec(&self.rotation, x);
        [0, 1, 2].map(|i| r[i] + self.translation[i])
    }

    /// `self` after `first`: x -> self(first(x)).
    pub fn after(&self, first: &Self) -> Self {
        Self {
            rotation: mat_mul(&self.rotation, &first.rotation),
            translation: self.apply(first.translation),
        }
    }

    /// The rotation of `angle` radians about the unit `axis` through `centre`, then the
    /// shift `shift`.
    pub fn about(axis: [f64; 3], angle: f64, centre: [f64; 3], shift: [f64; 3]) -> Self {
        let rotation = axis_angle(axis, angle);
        let rc = mat_vec(&rotation, centre);
        Self {
            rotation,
            translation: [0, 1, 2].map(|i| centre[i] - rc[i] + shift[i]),
        }
    }
}

/// R v.
pub fn mat_vec(r: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

/// A B.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// The rotation of `angle` radians about the unit `axis` (Rodrigues).
pub fn axis_angle(axis: [f64; 3], angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let [x, y, z] = axis;
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// The rotation of the unit quaternion (w, x, y, z).
pub fn quaternion(q: [f64; 4]) -> Mat3 {
    let [w, x, y, z] = q;
    [
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ]
}

/// The angle of a rotation matrix in degrees: atan2 of its skew part's norm and its
/// trace, accurate for small angles too (acos of the trace alone loses half the digits).
pub fn rotation_degrees(r: &Mat3) -> f64 {
    let cos = (r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0;
    let skew = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let sin = skew.iter().map(|v| v * v).sum::<f64>().sqrt() / 2.0;
    sin.atan2(cos).to_degrees()
}

#[cfg(test)]
impl Rigid {
    /// The inverse motion (tests only).
    pub(crate) fn inverse_for_test(&self) -> Self {
        let rt: Mat3 = std::array::from_fn(|i| std::array::from_fn(|j| self.rotation[j][i]));
        let t = mat_vec(&rt, self.translation);
        Self {
            rotation: rt,
            translation: t.map(|v| -v),
        }
    }
}
